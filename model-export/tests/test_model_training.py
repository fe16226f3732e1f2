"""Training on the synthetic stand-in: the loss falls, checkpoints resume exactly, losses behave."""

import numpy as np
import pytest
import torch

from duodance_train.constants import POS
from duodance_train.metrics import L_WRIST, R_WRIST
from duodance_train.losses import diffusion_losses
from duodance_train.presets import LossWeights, Preset, get_preset
from duodance_train.representation import canonicalize
from duodance_train.train import (TrainState, average_states, fit_normalizer, new_state, random_windows,
                                  synthetic_pairs, train)

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def pairs():
    return synthetic_pairs(takes=3, frames=400, audio_dims=80, seed=0)


def test_random_windows_are_canonical_at_frame_0(pairs):
    motion, audio = random_windows(pairs, 6, np.random.default_rng(0), mirror_prob=0.5)
    assert motion.shape == (6, 150, 524) and audio.shape == (6, 150, 80)
    for window in motion:
        np.testing.assert_allclose(canonicalize(window, 0), window, atol=1e-5)


def test_mirroring_flips_the_partner_side(pairs):
    """Same draws with and without mirroring: the follow's x in the lead's frame changes sign."""
    plain, _ = random_windows(pairs, 4, np.random.default_rng(5), mirror_prob=0.0)
    mirrored, _ = random_windows(pairs, 4, np.random.default_rng(5), mirror_prob=1.0)
    follow_pelvis_x = lambda m: m[:, 10, 262]  # noqa: E731
    np.testing.assert_allclose(follow_pelvis_x(mirrored), -follow_pelvis_x(plain), atol=1e-4)


def test_normalizer_has_positive_std_of_the_right_sizes(pairs):
    n = fit_normalizer(pairs, seed=0, windows=100)
    assert n.motion_mean.shape == n.motion_std.shape == (524,) and n.audio_std.shape == (80,)
    assert np.all(n.motion_std > 0) and np.all(n.audio_std > 0)


def test_perfect_prediction_has_zero_loss_and_a_wrong_one_does_not(pairs):
    n = fit_normalizer(pairs, seed=0, windows=100)
    motion, _ = random_windows(pairs, 2, np.random.default_rng(1))
    mean, std = torch.tensor(n.motion_mean, dtype=torch.float32), torch.tensor(n.motion_std, dtype=torch.float32)
    target = (torch.from_numpy(motion) - mean) / std
    low_noise = torch.zeros(len(target), dtype=torch.int64)
    same = diffusion_losses(target, target, low_noise, mean, std, LossWeights(), geometric_max_t=700, joint_affinity_max_t=1000)
    compared = ("simple", "velocity", "acceleration", "bone_length", "distance_map", "relative_orientation", "contact_label")
    assert all(float(same[k]) < 1e-6 for k in compared)
    jittered = target + 0.3 * torch.randn_like(target)
    wrong = diffusion_losses(jittered, target, low_noise, mean, std, LossWeights(), geometric_max_t=700, joint_affinity_max_t=1000)
    assert all(float(wrong[k]) > 1e-6 for k in compared)
    high_noise = diffusion_losses(jittered, target, low_noise + 999, mean, std, LossWeights(), geometric_max_t=700, joint_affinity_max_t=1000)
    assert float(high_noise["velocity"]) == 0 and float(high_noise["simple"]) == float(wrong["simple"])
    # Foot contact is not a comparison: the target's own feet slide a little while in contact,
    # and jitter makes the predicted feet slide more.
    assert float(wrong["foot_contact"]) > float(same["foot_contact"])


def _far_apart_couple(frames: int = 150) -> torch.Tensor:
    """(1, frames, 524) motion in metres whose every joint is metres from every other, lead and
    follow alike: the partner-loss tests then place the few joints they are about."""
    motion = torch.zeros(1, frames, 524)
    motion[..., POS] = torch.arange(66, dtype=torch.float32) * 10.0
    motion[..., 262:328] = -torch.arange(66, dtype=torch.float32) * 10.0
    return motion


def test_hands_held_in_the_data_but_apart_in_the_prediction_cost_joint_affinity_only():
    """The distance map is masked by the prediction, so it cannot pull apart hands together; the
    joint affinity (masked by the data) must. Two dancers, one joint pair: the lead's right wrist
    on the follow's left wrist in the target, 1.2 m away in the prediction."""
    zero = torch.zeros(())
    target = _far_apart_couple()
    lead_wrist, follow_wrist = 3 * R_WRIST, 262 + 3 * L_WRIST
    target[..., lead_wrist:lead_wrist + 3] = torch.tensor([0.0, 1.0, 0.0])
    target[..., follow_wrist:follow_wrist + 3] = torch.tensor([0.1, 1.0, 0.0])
    pred = target.clone()
    pred[..., follow_wrist] = 1.2
    mean, std = torch.zeros(524), torch.ones(524)
    low_noise = torch.zeros(1, dtype=torch.int64)
    same = diffusion_losses(target, target, low_noise, mean, std, LossWeights(), geometric_max_t=700, joint_affinity_max_t=1000)
    apart = diffusion_losses(pred, target, low_noise, mean, std, LossWeights(), geometric_max_t=700, joint_affinity_max_t=1000)
    assert float(same["joint_affinity"]) < 1e-9
    assert float(apart["distance_map"]) == float(zero)
    assert float(apart["joint_affinity"]) == pytest.approx(LossWeights().joint_affinity * 1.1**2, rel=1e-4)
    # Above T_BAR the hold still counts (its own bound), the other partner terms do not.
    high_noise = torch.full((1,), 900, dtype=torch.int64)
    noisy = diffusion_losses(pred, target, high_noise, mean, std, LossWeights(), geometric_max_t=700, joint_affinity_max_t=1000)
    assert float(noisy["joint_affinity"]) == pytest.approx(float(apart["joint_affinity"]))
    assert float(noisy["distance_map"]) == float(noisy["relative_orientation"]) == 0
    bounded = diffusion_losses(pred, target, high_noise, mean, std, LossWeights(), geometric_max_t=700, joint_affinity_max_t=700)
    assert float(bounded["joint_affinity"]) == 0


def test_a_joint_inside_the_partners_limb_costs_separation_unless_the_data_has_it_there():
    """The follow's forearm lies along z at x = 0; the lead's right wrist is 20 cm beside it in the
    data and 1 cm in the prediction (inside the arm). Every other joint is far from every other."""
    from duodance_train.metrics import L_ELBOW

    target = _far_apart_couple()
    lead_wrist, elbow, wrist = 3 * R_WRIST, 262 + 3 * L_ELBOW, 262 + 3 * L_WRIST
    target[..., elbow:elbow + 3] = torch.tensor([0.0, 1.0, 0.0])
    target[..., wrist:wrist + 3] = torch.tensor([0.0, 1.0, 0.3])
    target[..., lead_wrist:lead_wrist + 3] = torch.tensor([0.2, 1.0, 0.15])
    inside = target.clone()
    inside[..., lead_wrist] = 0.01
    mean, std = torch.zeros(524), torch.ones(524)
    low_noise = torch.zeros(1, dtype=torch.int64)

    def separation(pred, data, t=low_noise, max_t=1000):
        return diffusion_losses(pred, data, t, mean, std, LossWeights(), geometric_max_t=700, joint_affinity_max_t=max_t)["separation"]

    assert float(separation(target, target)) == 0
    inside.requires_grad_(True)
    cost = separation(inside, target)
    # one near pair (the wrist and the forearm), 4 cm short of the 5 cm margin, on every frame
    assert cost.item() == pytest.approx(LossWeights().separation * 0.04**2, rel=1e-4)
    cost.backward()
    assert float(inside.grad[..., lead_wrist].sum()) < 0  # descent moves the wrist out of the arm (+x)
    # As close as the data has it (a hand on the partner's arm) is not penetration.
    assert float(separation(inside.detach(), inside.detach())) == 0
    # Counted at every noise level the hold is, and bounded with it.
    assert float(separation(inside.detach(), target, low_noise + 900)) == pytest.approx(cost.item())
    assert float(separation(inside.detach(), target, low_noise + 900, max_t=700)) == 0


def test_short_training_run_lowers_the_loss(pairs):
    held_out = synthetic_pairs(takes=1, frames=300, audio_dims=80, seed=9)
    state = new_state(get_preset("tiny"), "mel", pairs, "synthetic", "-", seed=0, normalizer_windows=100)
    state = train(state, pairs, minutes=30.0, max_steps=20, threads=1, held_out=held_out, log=lambda _: None)  # max_steps ends it; minutes only guards
    totals = [h["total"] for h in state.history]  # logged at steps 1, 5, 10, 15, 20
    held = [h["held_out_total"] for h in state.history]
    assert state.step == 20 and len(totals) == len(held) == 5
    assert np.mean(totals[-2:]) < 0.5 * totals[0]
    assert held[-1] < 0.5 * held[0]  # a fixed held-out batch: the fall is not batch noise


def test_resumed_run_equals_a_straight_run(pairs, tmp_path):
    straight = train(new_state(get_preset("tiny"), "mel", pairs, "synthetic", "-", seed=1, normalizer_windows=100), pairs, minutes=1, max_steps=4,
                     threads=1, log=lambda _: None)
    checkpoint = tmp_path / "run.pt"
    train(new_state(get_preset("tiny"), "mel", pairs, "synthetic", "-", seed=1, normalizer_windows=100), pairs, minutes=1, max_steps=2,
          checkpoint=checkpoint, threads=1, log=lambda _: None)
    resumed = train(TrainState.load(checkpoint), pairs, minutes=1, max_steps=4, threads=1, log=lambda _: None)
    assert resumed.step == 4 and resumed.feature_set == "mel" and resumed.preset == get_preset("tiny")
    for a, b in zip(straight.model.state_dict().values(), resumed.model.state_dict().values()):
        torch.testing.assert_close(a, b)
    assert resumed.ema_steps == straight.ema_steps == 4
    for a, b in zip(straight.ema.state_dict().values(), resumed.ema.state_dict().values()):
        torch.testing.assert_close(a, b)


def test_moving_average_warms_up_then_follows_the_decay(pairs):
    state = new_state(get_preset("tiny"), "mel", pairs, "synthetic", "-", seed=2, normalizer_windows=100)
    start = [p.detach().clone() for p in state.model.parameters()]
    with torch.no_grad():
        for p in state.model.parameters():
            p.add_(1.0)
    state.update_ema()  # first update: decay (1 + 0) / (10 + 0) = 0.1
    for averaged, p0 in zip(state.ema.parameters(), start):
        torch.testing.assert_close(averaged, 0.1 * p0 + 0.9 * (p0 + 1.0))
    state.ema_steps = 10_000  # long past the warm-up: the preset's decay
    before = [p.detach().clone() for p in state.ema.parameters()]
    state.update_ema()
    decay = get_preset("tiny").ema_decay
    for averaged, b, p in zip(state.ema.parameters(), before, state.model.parameters()):
        torch.testing.assert_close(averaged, decay * b + (1 - decay) * p)
    weights, name = state.exported_weights()
    assert weights is state.ema and name == f"EMA {decay:g} over the last 10001 steps"
    assert state.exported_weights(raw=True) == (state.model, "last step")


def test_a_checkpoint_from_before_the_average_resumes_with_one_started_from_its_weights(pairs, tmp_path):
    state = train(new_state(get_preset("tiny"), "mel", pairs, "synthetic", "-", seed=3, normalizer_windows=100), pairs, minutes=1,
                  max_steps=2, threads=1, log=lambda _: None)
    checkpoint = tmp_path / "old.pt"
    state.save(checkpoint)
    saved = torch.load(checkpoint, weights_only=False)
    del saved["ema"], saved["ema_steps"]
    torch.save(saved, checkpoint)
    resumed = TrainState.load(checkpoint)
    assert resumed.ema_steps == 0 and resumed.exported_weights()[1] == "last step"
    for a, b in zip(resumed.model.state_dict().values(), resumed.ema.state_dict().values()):
        torch.testing.assert_close(a, b)


def test_a_slim_checkpoint_is_small_and_resumes_from_its_moving_average(pairs, tmp_path):
    state = train(new_state(get_preset("tiny"), "mel", pairs, "synthetic", "-", seed=4, normalizer_windows=100), pairs,
                  minutes=1, max_steps=3, threads=1, log=lambda _: None)
    full, slim = tmp_path / "full.pt", tmp_path / "slim.pt"
    state.save(full)
    state.save_slim(slim)
    assert slim.stat().st_size < 0.4 * full.stat().st_size
    resumed = TrainState.load(slim)
    assert (resumed.step, resumed.ema_steps, resumed.history) == (state.step, state.ema_steps, state.history)
    for ema, weights, loaded_ema in zip(state.ema.state_dict().values(), resumed.model.state_dict().values(),
                                        resumed.ema.state_dict().values()):
        torch.testing.assert_close(weights, ema, atol=1e-3, rtol=1e-3)  # half precision
        assert weights.dtype == ema.dtype and torch.equal(weights, loaded_ema)
    assert not resumed.optimizer.state  # fresh moments
    assert train(resumed, pairs, minutes=1, max_steps=4, threads=1, log=lambda _: None).step == 4


def test_a_preset_with_unknown_fields_is_refused_by_name():
    saved = get_preset("tiny").to_dict()
    assert Preset.from_dict(saved) == get_preset("tiny")
    with pytest.raises(ValueError, match="preconditioning"):
        Preset.from_dict({**saved, "preconditioning": "edm"})
    with pytest.raises(ValueError, match=r"preset.losses .*'spin'"):
        Preset.from_dict({**saved, "losses": {**saved["losses"], "spin": 1.0}})
    older = dict(saved)
    del older["ema_decay"]  # a field added after the checkpoint: its default
    assert Preset.from_dict(older).ema_decay == get_preset("tiny").ema_decay


def test_two_branched_runs_average_tensor_by_tensor_and_the_export_names_the_average(pairs, tmp_path):
    start = train(new_state(get_preset("tiny"), "mel", pairs, "synthetic", "-", seed=3, normalizer_windows=100), pairs,
                  minutes=1, max_steps=2, threads=1, log=lambda _: None)
    start.save(tmp_path / "start.pt")
    a = train(TrainState.load(tmp_path / "start.pt"), pairs, minutes=1, max_steps=4, threads=1, log=lambda _: None)
    b_start = TrainState.load(tmp_path / "start.pt")
    b_start.preset = b_start.preset.with_loss_weights({"simple": 2.0})
    b = train(b_start, pairs, minutes=1, max_steps=4, threads=1, log=lambda _: None)
    a_ema, b_ema = ([t.clone() for t in s.ema.state_dict().values()] for s in (a, b))
    assert any(not torch.equal(x, y) for x, y in zip(a_ema, b_ema))
    minutes_a, minutes_b = a.minutes, b.minutes

    averaged = average_states(a, b, 0.25, "0.25·A + 0.75·B")
    for mixed, x, y in zip(averaged.ema.state_dict().values(), a_ema, b_ema):
        torch.testing.assert_close(mixed, 0.25 * x + 0.75 * y)
    assert minutes_a < averaged.minutes < minutes_a + minutes_b  # the shared start counted once
    averaged.save(tmp_path / "averaged.pt")
    weights, name = TrainState.load(tmp_path / "averaged.pt").exported_weights()
    assert name == "0.25·A + 0.75·B"
    for x, y in zip(weights.state_dict().values(), averaged.ema.state_dict().values()):
        torch.testing.assert_close(x, y)
    averaged.update_ema()  # training on: the EMA is this run's again
    assert averaged.exported_weights()[1].startswith("EMA ")

    other_features = TrainState.load(tmp_path / "start.pt")
    other_features.feature_set = "baseline"
    with pytest.raises(ValueError, match="features or data"):
        average_states(b, other_features, 0.5, "")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        average_states(b, b, 1.5, "")


def _standing_couple(follow_x: float) -> torch.Tensor:
    """(1, 150, 524) metres: both dancers as one vertical line of the capsule joints (feet at
    y = 0, head at 1.7 m), the lead at x = 0, the follow at x = follow_x; the other joints far away."""
    from duodance_train.constants import BODY_CAPSULES

    motion = _far_apart_couple()
    heights = {0: 1.0, 9: 1.4, 15: 1.7, 1: 0.95, 2: 0.95, 4: 0.5, 5: 0.5, 7: 0.08, 8: 0.08,
               16: 1.45, 17: 1.45, 18: 1.2, 19: 1.2}
    assert set(heights) == {j for a, b, _ in BODY_CAPSULES for j in (a, b)}
    for base, x in ((0, 0.0), (262, follow_x)):
        for joint, y in heights.items():
            motion[..., base + 3 * joint:base + 3 * joint + 3] = torch.tensor([x, y, 0.0])
    return motion


def test_partners_bodies_inside_each_other_cost_capsule_overlap_unless_the_data_has_them_there():
    mean, std = torch.zeros(524), torch.ones(524)
    t = torch.zeros(1, dtype=torch.int64)

    def overlap(pred, data, max_t=1000):
        return diffusion_losses(pred, data, t, mean, std, LossWeights(), geometric_max_t=700,
                                joint_affinity_max_t=max_t)["capsule_overlap"]

    apart, inside = _standing_couple(1.0), _standing_couple(0.2)
    assert float(overlap(apart, apart)) == 0
    assert float(overlap(inside, inside)) == 0  # as deep as the data: allowed
    pred = inside.clone().requires_grad_(True)
    cost = overlap(pred, apart)
    # the torsos (13 + 13 cm) reach 6 cm into each other; the thinner pairs less or not at all
    assert 0 < cost.item() <= LossWeights().capsule_overlap * 0.06**2 + 1e-9
    cost.backward()
    assert float(pred.grad[..., 262].sum()) < 0 < float(pred.grad[..., 0].sum())  # descent moves them apart
    assert float(overlap(inside, apart, max_t=-1)) == 0  # bounded by the hold's noise levels


def test_feet_below_the_datas_floor_cost_floor():
    mean, std = torch.zeros(524), torch.ones(524)
    t = torch.zeros(1, dtype=torch.int64)
    data = _standing_couple(1.0)
    sunk = data.clone()
    sunk[..., 3 * 7 + 1] = -0.05  # the lead's left ankle 5 cm under the floor
    floor = lambda pred, target: diffusion_losses(pred, target, t, mean, std, LossWeights(), 700, 1000)["floor"]
    assert float(floor(data, data)) == 0
    # one of 8 foot joints (2 dancers × 4) 5 cm under on every frame
    assert floor(sunk, data).item() == pytest.approx(LossWeights().floor * 0.05**2 / 8, rel=1e-4)
    assert float(floor(sunk, sunk)) == 0  # a take that stands that low is not pushed up


def test_body_capsules_are_the_rust_measures():
    import re
    from pathlib import Path

    from duodance_train.constants import BODY_CAPSULES

    rust = (Path(__file__).resolve().parents[2] / "server/crates/motion/src/contact_metrics.rs").read_text()
    listed = re.search(r"pub const CAPSULES: \[\(usize, usize, f32\); \d+\] = \[(.*?)\];", rust, re.S).group(1)
    parsed = [(int(a), int(b), float(r)) for a, b, r in re.findall(r"\((\d+), (\d+), ([0-9.]+)\)", listed)]
    assert parsed == BODY_CAPSULES

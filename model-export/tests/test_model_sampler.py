"""The reference sampler: canonical transforms, windows, guidance, constraints, assembly."""

import math

import numpy as np
import pytest

from duodance_train.diffusion import cosine_alphas_cumprod
from duodance_train.sampler import (
    Constraints, Denoiser, EarlyGuidance, Normalizer, Rigid, SamplerError, apply_constraints, assemble, audio_windows, canonical_transform,
    lead_window_transforms, sample_song, window_count,
)
from duodance_train.rotations import yaw_rotation
from duodance_train.train import synthetic_pairs

ALPHAS = cosine_alphas_cumprod(1000)


def world_motion(frames, seed=3):
    """A synthetic pair motion in world coordinates, canonical at frame 0 (as a song starts)."""
    motion = synthetic_pairs(takes=1, frames=frames, audio_dims=2, seed=seed)[0].motion
    return canonical_transform(motion[0]).apply(motion)


def identity_normalizer(audio_dims=2):
    return Normalizer(np.zeros(524), np.ones(524), np.zeros(audio_dims), np.ones(audio_dims))


def lead_joints(frame):
    return frame[:66].reshape(22, 3)


def test_rotation_y_matches_the_contract_formula():
    a = 0.7
    x, z = 0.3, -1.2
    p = yaw_rotation(a) @ np.array([x, 5.0, z])
    np.testing.assert_allclose(p, [x * math.cos(a) + z * math.sin(a), 5.0, -x * math.sin(a) + z * math.cos(a)])


def test_canonical_transform_puts_the_lead_at_the_origin_facing_plus_z():
    motion = synthetic_pairs(takes=1, frames=40, audio_dims=2, seed=5)[0].motion
    for f in (0, 17, 39):
        canon = canonical_transform(motion[f]).apply(motion[f])
        joints = lead_joints(canon)
        assert abs(joints[0, 0]) < 1e-9 and abs(joints[0, 2]) < 1e-9
        assert joints[0, 1] == pytest.approx(lead_joints(motion[f])[0, 1])  # height unchanged
        across = (joints[2] - joints[1]) + (joints[17] - joints[16])
        assert across[0] < 0 and abs(across[2]) < 1e-9  # right side at −X ⇒ facing +Z
        # A rigid motion: distances and the follow's 6D rotations and contacts are unchanged.
        assert np.linalg.norm(joints[4] - joints[21]) == pytest.approx(np.linalg.norm(lead_joints(motion[f])[4] - lead_joints(motion[f])[21]))
        np.testing.assert_array_equal(canon[262 + 132 :], motion[f][262 + 132 :])


def test_rigid_inverse_and_composition():
    motion = world_motion(10)
    a, b = canonical_transform(motion[3]), Rigid(yaw_rotation(1.1), np.array([0.4, 0.0, -2.0]))
    np.testing.assert_allclose(a.inverse().apply(a.apply(motion)), motion, atol=1e-12)
    np.testing.assert_allclose(a.then(b).apply(motion), b.apply(a.apply(motion)), atol=1e-12)


def test_window_count_and_audio_windows():
    assert [window_count(f) for f in (1, 150, 151, 225, 226, 601)] == [1, 1, 2, 2, 3, 8]
    audio = np.arange(160, dtype=np.float32)[:, None] + 1
    windows = audio_windows(audio)
    assert windows.shape == (2, 150, 1)
    assert windows[1, 0, 0] == 76 and windows[1, 84, 0] == 160 and np.all(windows[1, 85:] == 0)
    with pytest.raises(SamplerError):
        window_count(0)


def test_assembly_of_consistent_windows_reproduces_the_song():
    """Cut a world motion into windows exactly as the sampler sees them (window k canonical at song
    frame 75k); assembling them must give the song back, overlaps and all."""
    song = world_motion(400)
    k_windows = window_count(len(song))
    padded = np.concatenate([song, np.repeat(song[-1:], 75 * (k_windows + 1) - len(song), axis=0)])
    windows = [padded[:150]]
    for k in range(1, k_windows):
        windows.append(canonical_transform(padded[75 * k]).apply(padded[75 * k : 75 * k + 150]))
    motion, to_world = assemble(np.stack(windows), len(song))
    np.testing.assert_allclose(motion, song, atol=1e-9)
    assert len(to_world) == k_windows


def test_stitching_replaces_each_first_half_by_the_previous_second_half():
    rng = np.random.default_rng(0)
    world = np.stack([world_motion(150, seed=s) for s in range(4)]) + 0.01 * rng.standard_normal((4, 150, 524))
    apply_constraints(world, Constraints(), [], stitch=True)
    for k in range(1, 4):
        expected = canonical_transform(world[k - 1, 75]).apply(world[k - 1, 75:])
        np.testing.assert_allclose(world[k, :75], expected, atol=1e-12)
    untouched = world.copy()
    apply_constraints(untouched, Constraints(), [], stitch=False)
    np.testing.assert_array_equal(untouched, world)


def test_lead_window_transforms_make_the_lead_canonical_at_each_window_start():
    lead = world_motion(300)[:, :262]
    transforms = lead_window_transforms(lead, window_count(300))
    assert len(transforms) == 3
    for k, to_window in enumerate(transforms):
        joints = lead_joints(to_window.apply(lead[75 * k]))
        assert abs(joints[0, 0]) < 1e-9 and abs(joints[0, 2]) < 1e-9


def constant_denoiser(cond_value, uncond_value, calls=None):
    """A Denoiser whose context is the audio mask (one value per row) and whose step predicts
    cond_value or uncond_value by it; calls records (rows, mask, timestep) of every step call."""
    def encode_audio(audio, mask):
        return (mask.copy(),)

    def denoise(x_t, timestep, context):
        (mask,) = context
        if calls is not None:
            calls.append((x_t.shape[0], mask.copy(), timestep.copy()))
        out = np.where(mask[:, None, None] > 0.5, cond_value, uncond_value)
        return np.broadcast_to(out, x_t.shape).astype(np.float32)
    return Denoiser(encode_audio, denoise)


def test_guidance_combines_conditional_and_unconditional_rows():
    """One step (t = 999 → −1) returns the guided x0: u + g·(c − u), per window."""
    frames = 100
    calls = []
    base = world_motion(150)[None]
    cond, uncond = (base + 0.5).astype(np.float32), base.astype(np.float32)
    result = sample_song(constant_denoiser(cond, uncond, calls), np.zeros((frames, 2), np.float32), identity_normalizer(),
                         ALPHAS, steps=1, guidance=2.5, eta=0.0, noise=np.zeros((1, 150, 524), np.float32))
    np.testing.assert_allclose(result.motion, (base + 1.25)[0, :frames], atol=1e-5)
    rows, mask, timestep = calls[0]
    assert rows == 2 and list(mask) == [1.0, 0.0] and list(timestep) == [999, 999]


def test_a_half_whose_weight_is_zero_is_not_run():
    """Guidance 1 (a guidance-distilled model) runs the conditional rows alone, guidance 0 the
    unconditional ones; the early steps of a schedule that starts above 1 still run both."""
    base = world_motion(150)[None]
    cond, uncond = (base + 0.5).astype(np.float32), base.astype(np.float32)
    for guidance, early, want_masks, want in ((1.0, None, [[1.0]] * 2, 0.5), (0.0, None, [[0.0]] * 2, 0.0),
                                              (1.0, EarlyGuidance(500, 3.0), [[1.0, 0.0], [1.0]], 0.5)):
        calls = []
        result = sample_song(constant_denoiser(cond, uncond, calls), np.zeros((100, 2), np.float32), identity_normalizer(),
                             ALPHAS, steps=2, guidance=guidance, eta=0.0, noise=np.zeros((1, 150, 524), np.float32),
                             early_guidance=early)
        assert [list(mask) for _, mask, _ in calls] == want_masks
        np.testing.assert_allclose(result.motion, (base + want)[0, :100], atol=1e-5)


def test_early_guidance_weights_only_the_steps_at_or_above_its_min_t():
    """4 steps from t = 999, 749, 499, 249: the result is the last step's guided x0 (from t = 249),
    so the early weight shows in it only when min_t ≤ 249."""
    base = world_motion(150)[None]
    cond, uncond = (base + 0.5).astype(np.float32), base.astype(np.float32)
    for min_t, offset in ((250, 1.0), (249, 2.0)):
        result = sample_song(constant_denoiser(cond, uncond), np.zeros((100, 2), np.float32), identity_normalizer(), ALPHAS,
                             steps=4, guidance=2.0, eta=0.0, noise=np.zeros((1, 150, 524), np.float32),
                             early_guidance=EarlyGuidance(min_t, 4.0))
        np.testing.assert_allclose(result.motion, (base + offset)[0, :100], atol=1e-5)
    with pytest.raises(SamplerError, match="early guidance"):
        sample_song(constant_denoiser(cond, uncond), np.zeros((100, 2), np.float32), identity_normalizer(), ALPHAS,
                    steps=1, guidance=2.0, eta=0.0, noise=np.zeros((1, 150, 524), np.float32),
                    early_guidance=EarlyGuidance(0, math.inf))


def test_max_batch_splits_rows_without_changing_the_result():
    calls = []
    song = world_motion(150)[None].astype(np.float32)
    kwargs = dict(steps=2, guidance=2.0, eta=0.0, noise=np.zeros((3, 150, 524), np.float32))
    audio = np.zeros((300, 2), np.float32)
    full = sample_song(constant_denoiser(song, song), audio, identity_normalizer(), ALPHAS, **kwargs)
    split = sample_song(constant_denoiser(song, song, calls), audio, identity_normalizer(), ALPHAS, max_batch=4, **kwargs)
    np.testing.assert_array_equal(full.motion, split.motion)
    assert [c[0] for c in calls] == [4, 2, 4, 2]


def test_the_audio_context_is_encoded_once_per_request_not_per_step():
    """Every window's context once (in max_batch chunks), the null context once as one row; the
    step calls get window k's context on conditional row k and the null one on every other row."""
    encoded, stepped = [], []
    song = world_motion(150)[None].astype(np.float32)

    def encode_audio(audio, mask):
        encoded.append(mask.copy())
        return (audio[:, :1, 0] + 10 * mask[:, None],)  # (N, 1): the window's first audio value, + 10 if kept

    def denoise(x_t, timestep, context):
        stepped.append(context[0][:, 0].copy())
        return np.broadcast_to(song, x_t.shape).astype(np.float32)

    audio = np.repeat(np.arange(300, dtype=np.float32)[:, None], 2, axis=1)  # frame index as the feature
    sample_song(Denoiser(encode_audio, denoise), audio, identity_normalizer(), ALPHAS, steps=5, guidance=2.0, eta=0.0,
                noise=np.zeros((3, 150, 524), np.float32), max_batch=2)
    assert [list(m) for m in encoded] == [[1.0, 1.0], [1.0], [0.0]]
    assert len(stepped) == 5 * 3  # 6 rows per step in chunks of 2
    window_starts = [0.0, 75.0, 150.0]
    np.testing.assert_array_equal(np.concatenate(stepped[:3]), [10 + s for s in window_starts] + [0.0, 0.0, 0.0])


def test_prefix_and_reactive_constraints_hold_in_the_output():
    song = world_motion(200)
    rng = np.random.default_rng(2)
    noisy = (song[:150] + 0.1 * rng.standard_normal((150, 524)))[None].astype(np.float32)
    audio = np.zeros((200, 2), np.float32)
    kwargs = dict(steps=3, guidance=1.0, eta=0.0, noise=np.zeros((2, 150, 524), np.float32))
    prefix = sample_song(constant_denoiser(noisy, noisy), audio, identity_normalizer(), ALPHAS,
                         constraints=Constraints(prefix=song[:30]), **kwargs)
    np.testing.assert_allclose(prefix.motion[:30], song[:30], atol=1e-5)
    reactive = sample_song(constant_denoiser(noisy, noisy), audio, identity_normalizer(), ALPHAS,
                           constraints=Constraints(lead=song[:, :262]), **kwargs)
    np.testing.assert_allclose(reactive.motion[:, :262], song[:, :262], atol=1e-5)


def test_bad_inputs_raise_sampler_errors():
    denoise = constant_denoiser(0.0, 0.0)
    audio = np.zeros((100, 2), np.float32)
    with pytest.raises(SamplerError, match="noise"):
        sample_song(denoise, audio, identity_normalizer(), ALPHAS, steps=2, guidance=1, eta=0, noise=np.zeros((2, 150, 524)))
    with pytest.raises(SamplerError, match="step_noise"):
        sample_song(denoise, audio, identity_normalizer(), ALPHAS, steps=2, guidance=1, eta=0.5, noise=np.zeros((1, 150, 524)))
    with pytest.raises(SamplerError, match="audio features"):
        sample_song(denoise, np.zeros((100, 3), np.float32), identity_normalizer(), ALPHAS, steps=2, guidance=1, eta=0,
                    noise=np.zeros((1, 150, 524)))
    with pytest.raises(SamplerError, match="prefix"):
        sample_song(denoise, audio, identity_normalizer(), ALPHAS, steps=2, guidance=1, eta=0, noise=np.zeros((1, 150, 524)),
                    constraints=Constraints(prefix=np.zeros((151, 524))))

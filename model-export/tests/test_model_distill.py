"""Guidance distillation on the tiny preset: the student learns the teacher's guided rows, resumes,
and exports as a one-row-per-step model that names its teacher."""

import json

import numpy as np
import pytest
import torch

from duodance_train.diffusion import cosine_alphas_cumprod
from duodance_train.distill import (Chains, GuidanceSchedule, HeldOutTrajectories, Teacher, adopt_dataset, distill,
                                    new_student)
from duodance_train.export import TrainingCard, build_manifest, model_card
from duodance_train.presets import get_preset
from duodance_train.sampler import EarlyGuidance
from duodance_train.train import TrainState, new_state, synthetic_pairs, train

torch.set_num_threads(1)
SCHEDULE = GuidanceSchedule(3.0, EarlyGuidance(700, 5.0), steps=10)


@pytest.fixture(scope="module")
def pairs():
    return synthetic_pairs(takes=3, frames=400, audio_dims=80, seed=0)


@pytest.fixture(scope="module")
def teacher_path(pairs, tmp_path_factory):
    """A tiny model trained a few steps (its conditional and unconditional rows differ)."""
    path = tmp_path_factory.mktemp("teacher") / "teacher.pt"
    train(new_state(get_preset("tiny"), "mel", pairs, "synthetic", "-", seed=0, normalizer_windows=100), pairs,
          minutes=1, max_steps=10, threads=1, checkpoint=path, log=lambda _: None)
    return path


def normalizer_of(state):
    n = state.normalizer
    return lambda m, a: (torch.from_numpy(((m - n.motion_mean) / n.motion_std).astype(np.float32)),
                         torch.from_numpy(((a - n.audio_mean) / n.audio_std).astype(np.float32)))


def test_the_schedule_weights_the_early_steps_and_round_trips():
    assert SCHEDULE.weight_at(torch.tensor([0, 699, 700, 999])).tolist() == [3.0, 3.0, 5.0, 5.0]
    assert GuidanceSchedule.from_dict(SCHEDULE.to_dict()) == SCHEDULE
    plain = GuidanceSchedule(2.0, None, 50)
    assert GuidanceSchedule.from_dict(plain.to_dict()) == plain
    assert "early_guidance" not in plain.to_dict()  # the manifest schema has no null for it


def test_the_teacher_target_is_the_guided_combination(teacher_path):
    model = TrainState.load(teacher_path).exported_weights()[0].eval()
    x_t, t, audio = torch.randn(3, 150, 524), torch.tensor([10, 800, 999]), torch.randn(3, 150, 80)
    guided, uncond = Teacher(model, SCHEDULE)(x_t, t, audio)
    with torch.no_grad():
        c, u = model(x_t, t, audio, torch.ones(3)), model(x_t, t, audio, torch.zeros(3))
    torch.testing.assert_close(uncond, u)
    torch.testing.assert_close(guided, u + torch.tensor([3.0, 5.0, 5.0])[:, None, None] * (c - u))


def test_chains_walk_the_schedule_and_restart_from_noise(pairs, teacher_path):
    state = TrainState.load(teacher_path)
    teacher = Teacher(state.exported_weights()[0].eval(), SCHEDULE)
    chains = Chains(4, pairs, teacher, normalizer_of(state), cosine_alphas_cumprod(1000), np.random.default_rng(0), 0.0)
    times = [-1 + (j * 1000) // 10 for j in range(11)]
    seen = []
    for _ in range(12):
        index = chains.index.clone()
        _, t, _, _, _ = chains.step()
        assert t.tolist() == [times[j] for j in index.tolist()]
        seen.append(index)
    steps = torch.stack(seen)  # (12, 4): each chain counts down by one and restarts at 10 after 1
    for a, b in zip(steps[:-1], steps[1:]):
        assert all((y == x - 1) or (x == 1 and y == 10) for x, y in zip(a.tolist(), b.tolist()))


def test_distillation_lowers_the_held_out_error_and_resumes(pairs, teacher_path, tmp_path):
    held_out = synthetic_pairs(takes=1, frames=300, audio_dims=80, seed=9)
    student = new_student(teacher_path, SCHEDULE, lr=1e-3)
    assert student.preset.sampler_guidance == 1.0 and student.preset.sampler_steps == 10
    assert student.preset.sampler_early_guidance is None and student.distillation["teacher_step"] == 10
    checkpoint = tmp_path / "student.pt"
    distill(student, pairs, held_out, minutes=1, max_steps=20, checkpoint=checkpoint, threads=1, log=lambda _: None)
    resumed = distill(TrainState.load(checkpoint), pairs, held_out, minutes=1, max_steps=30, threads=1, log=lambda _: None)
    held = [h["held_out_total"] for h in resumed.history]
    assert resumed.step == 30 and resumed.distillation == student.distillation
    assert held[-1] < 0.7 * held[0]  # a fixed set of teacher states: the fall is not batch noise

    card = TrainingCard(resumed.step, resumed.minutes, "synthetic", "-", weights="EMA", distillation=resumed.distillation)
    manifest = build_manifest(name="t", version="t-1", description="d", preset=resumed.preset, feature_set="mel",
                              normalizer=resumed.normalizer, alphas_cumprod=cosine_alphas_cumprod(1000), card=card)
    assert manifest["sampler"] == {"steps": 10, "eta": 0.0, "guidance": 1.0}
    assert manifest["training"]["distillation"]["guidance"] == 3.0
    json.dumps(manifest)
    assert "Guidance-distilled" in model_card(manifest, 1, 0.0, "")


def test_a_changed_teacher_is_refused(pairs, teacher_path, tmp_path):
    student = new_student(teacher_path, SCHEDULE, lr=1e-3)
    student.distillation = {**student.distillation, "teacher_sha256": "0" * 64}
    with pytest.raises(ValueError, match="changed"):
        distill(student, pairs, None, minutes=1, max_steps=1, threads=1, log=lambda _: None)


def test_a_new_student_adopts_todays_dataset_and_keeps_its_teachers_on_record(teacher_path, tmp_path):
    student = new_student(teacher_path, SCHEDULE, lr=1e-3)
    teachers = student.dataset_sha256
    adopt_dataset(student, "f" * 64)
    assert (student.dataset_sha256, student.distillation["teacher_dataset_sha256"]) == ("f" * 64, teachers)
    student.save(tmp_path / "student.pt")
    assert TrainState.load(tmp_path / "student.pt").distillation["teacher_dataset_sha256"] == teachers
    student.step = 1
    with pytest.raises(ValueError, match="new student"):
        adopt_dataset(student, "e" * 64)


def test_held_out_trajectories_score_the_teacher_itself_as_zero_at_guidance_one(pairs, teacher_path):
    """At guidance 1 the guided target is the conditional row, so the teacher scores 0."""
    state = TrainState.load(teacher_path)
    model = state.exported_weights()[0].eval()
    held = HeldOutTrajectories(pairs, Teacher(model, GuidanceSchedule(1.0, None, 10)), normalizer_of(state),
                               cosine_alphas_cumprod(1000), seed=0)
    assert len(held.t) == 8 * 2
    assert held(model) < 1e-10

"""Guidance distillation: a student copy of the model learns to give in one conditional row what
the teacher gives with two under its guidance schedule (Meng et al. 2023, "On distillation of
guided diffusion models", stage one, with the schedule fixed instead of an input).

The teacher's guided prediction at step t is `x0_g = x0_u + w(t)·(x0_c − x0_u)` (w: the manifest's
guidance, `early_guidance` at t ≥ its min_t). The student starts as the teacher and is trained by
MSE, in normalised units, on x0_g for conditional rows and on the teacher's own x0_u for null-audio
rows, so that the student's null row stays the teacher's unconditional model and a guidance weight
g applied on the student is g·w(t) on the teacher. The sampler then runs one row per window and
step instead of two: the rows whose guidance weight is 1 skip the unconditional half
(sampler.sample_song, and the Rust sampler).

Where the rows come from, per optimiser step of `preset.batch` rows:
- on-policy rows: `chains` teacher trajectories, each a window of training music denoised by the
  teacher's guided DDIM over the sampler's `steps`; every optimiser step advances each chain by one
  step, and the states it passes through (x_t at the sampler's timesteps, off the data manifold in
  the way guided sampling is) are the rows. A finished chain restarts from pure noise on a new
  window; at the start chain c is placed at a random step with x_t drawn from q(x_t | data) so the
  chains are spread over the schedule.
- data rows: training windows noised with q(x_t | x0) at a uniform t ∈ [0, 999], so that other
  step counts than the distilled one stay covered.

Resumable like training: the checkpoint is a TrainState whose `distillation` names the teacher
(path and content sha256) and the schedule; the chains are drawn afresh on resume.
"""

from __future__ import annotations

import copy
import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from .diffusion import cosine_alphas_cumprod, ddim_timesteps, q_sample
from .model import DuetDenoiser
from .sampler import EarlyGuidance
from .train import TrainingPair, TrainState, make_optimizer, random_windows, run_optimiser_steps

REPO = Path(__file__).resolve().parents[3]  # teacher paths are kept relative to the repository root
HELD_OUT_CHAINS = 8  # teacher trajectories on the test split, scored at every log point
HELD_OUT_EVERY = 5  # of their states, every 5th step is scored (10 per chain at 50 steps)


@dataclass(frozen=True)
class GuidanceSchedule:
    """What the student learns to reproduce: the teacher's weight w(t) and the DDIM steps whose
    timesteps the on-policy rows sit on."""

    guidance: float
    early: EarlyGuidance | None
    steps: int

    def weight_at(self, t: torch.Tensor) -> torch.Tensor:
        """t: (B,) i64 → w(t): (B,) f32."""
        w = torch.full(t.shape, self.guidance, dtype=torch.float32)
        if self.early is not None:
            w[t >= self.early.min_t] = self.early.weight
        return w

    def to_dict(self) -> dict:
        """The manifest's `training.distillation` record: `early_guidance` only when the schedule has one
        (the schema has no null for it)."""
        values = {"guidance": self.guidance, "steps": self.steps}
        if self.early is not None:
            values["early_guidance"] = {"min_t": self.early.min_t, "weight": self.early.weight}
        return values

    @staticmethod
    def from_dict(values: dict) -> "GuidanceSchedule":
        early = values.get("early_guidance")
        return GuidanceSchedule(float(values["guidance"]), early and EarlyGuidance(int(early["min_t"]), float(early["weight"])),
                                int(values["steps"]))


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def new_student(teacher_path: Path, schedule: GuidanceSchedule, lr: float, seed: int = 0) -> TrainState:
    """A student TrainState from the teacher's checkpoint: the teacher's exported weights (its EMA)
    as the starting point, a fresh optimiser and moving average, an empty history, and a preset
    whose default sampler is the distilled one (guidance 1 over `schedule.steps` steps)."""
    teacher_path = Path(teacher_path).resolve()
    teacher = TrainState.load(teacher_path)
    weights, weights_name = teacher.exported_weights()
    model = copy.deepcopy(weights).train().requires_grad_(True)
    preset = replace(teacher.preset, lr=lr, lr_decay_from=0, lr_decay_to=0, sampler_steps=schedule.steps,
                     sampler_guidance=1.0, sampler_early_guidance_min_t=None, sampler_early_guidance=None)
    return TrainState(
        model, make_optimizer(model, preset), preset, teacher.feature_set, teacher.normalizer, teacher.dataset,
        teacher.dataset_sha256, step=0, minutes=0.0, history=[], seed=seed,
        distillation={
            "teacher": str(teacher_path.relative_to(REPO) if teacher_path.is_relative_to(REPO) else teacher_path),
            "teacher_sha256": file_sha256(teacher_path), "teacher_step": teacher.step,
            "teacher_minutes": round(teacher.minutes, 2), "teacher_weights": weights_name, **schedule.to_dict(),
        },
    )


def adopt_dataset(student: TrainState, dataset_sha256: str) -> None:
    """Lets a new student learn its teacher on today's dataset: the same takes and split, with the
    features of the current front end (e.g. after an audio decoder fix changed a few pieces). The
    teacher's own dataset stays on record in `distillation`; a resumed student must then see the
    adopted one again (train.array_checksum)."""
    if student.step != 0:
        raise ValueError("only a new student can change its dataset")
    student.distillation["teacher_dataset_sha256"] = student.dataset_sha256
    student.dataset_sha256 = dataset_sha256


def load_teacher(state: TrainState) -> DuetDenoiser:
    """The frozen teacher a student names, refusing a checkpoint that changed since."""
    path = REPO / state.distillation["teacher"]  # an absolute path stays itself
    if file_sha256(path) != state.distillation["teacher_sha256"]:
        raise ValueError(f"the teacher {path} changed since the student was made from it")
    return TrainState.load(path).exported_weights()[0].eval().requires_grad_(False)


class Teacher:
    """The teacher's two predictions for a batch of rows, and its guided one."""

    def __init__(self, model: DuetDenoiser, schedule: GuidanceSchedule):
        self.model, self.schedule = model, schedule

    @torch.no_grad()
    def __call__(self, x_t, timestep, audio) -> tuple[torch.Tensor, torch.Tensor]:
        """x_t: (B, 150, 524), timestep: (B,), audio: (B, 150, A), all normalised → (guided x0,
        unconditional x0), each (B, 150, 524)."""
        b = len(x_t)
        mask = torch.cat((torch.ones(b), torch.zeros(b)))
        pred = self.model(torch.cat((x_t, x_t)), torch.cat((timestep, timestep)), torch.cat((audio, audio)), mask)
        cond, uncond = pred[:b], pred[b:]
        return uncond + self.schedule.weight_at(timestep)[:, None, None] * (cond - uncond), uncond


def _ddim(x_t: torch.Tensor, x0: torch.Tensor, a_t: torch.Tensor, a_next: torch.Tensor) -> torch.Tensor:
    """Deterministic DDIM rows (diffusion.ddim_step at eta 0): a_t, a_next: (B,) ᾱ, a_next = 1 at
    the clean end."""
    a_t, a_next = a_t[:, None, None], a_next[:, None, None]
    eps = (x_t - a_t.sqrt() * x0) / (1 - a_t).sqrt()
    return a_next.sqrt() * x0 + (1 - a_next).sqrt() * eps


class Chains:
    """`count` teacher trajectories over the schedule's DDIM steps, advanced one step per call."""

    def __init__(self, count: int, pairs: list[TrainingPair], teacher: Teacher, normalize, alphas: np.ndarray,
                 rng: np.random.Generator, mirror_prob: float):
        self.pairs, self.teacher, self.normalize, self.rng, self.mirror_prob = pairs, teacher, normalize, rng, mirror_prob
        times = ddim_timesteps(teacher.schedule.steps, len(alphas))
        self.times = torch.tensor(times)  # (steps + 1,), times[0] = −1
        self.alpha = torch.tensor([1.0] + list(alphas), dtype=torch.float32)  # ᾱ(t) at index t + 1
        motion, audio = self._windows(count)
        self.audio = audio
        self.index = torch.from_numpy(rng.integers(1, teacher.schedule.steps + 1, count))  # j: at t_j
        t = self.times[self.index]
        self.x_t = q_sample(motion, t, torch.from_numpy(rng.standard_normal(motion.shape, dtype=np.float32)),
                            self.alpha[1:])

    def _windows(self, count: int) -> tuple[torch.Tensor, torch.Tensor]:
        motion, audio = random_windows(self.pairs, count, self.rng, self.mirror_prob)
        return self.normalize(motion, audio)

    def step(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """→ the rows at the chains' current states (x_t, t, audio, guided x0, unconditional x0);
        then every chain moves one DDIM step on the guided x0, and finished ones restart."""
        x_t, t, audio = self.x_t, self.times[self.index], self.audio
        guided, uncond = self.teacher(x_t, t, audio)
        t_next = self.times[self.index - 1]
        self.x_t = _ddim(x_t, guided, self.alpha[t + 1], self.alpha[t_next + 1])
        self.index = self.index - 1
        done = self.index == 0
        if done.any():
            n = int(done.sum())
            _, fresh_audio = self._windows(n)
            self.audio = self.audio.clone()
            self.audio[done] = fresh_audio
            self.x_t[done] = torch.from_numpy(self.rng.standard_normal((n, *x_t.shape[1:]), dtype=np.float32))
            self.index[done] = self.teacher.schedule.steps
        return x_t, t, audio, guided, uncond


class HeldOutTrajectories:
    """Teacher trajectories on held-out music from fixed noise: the states every HELD_OUT_EVERY-th
    step with their guided targets, so points of the distillation curve compare across resumes."""

    def __init__(self, pairs: list[TrainingPair], teacher: Teacher, normalize, alphas: np.ndarray, seed: int):
        rng = np.random.default_rng([seed, 2_000_000_011])
        chains = Chains(HELD_OUT_CHAINS, pairs, teacher, normalize, alphas, rng, 0.0)
        chains.index[:] = teacher.schedule.steps
        chains.x_t = torch.from_numpy(rng.standard_normal(chains.x_t.shape, dtype=np.float32))
        rows = []
        for i in range(teacher.schedule.steps):
            x_t, t, audio, guided, _ = chains.step()
            if i % HELD_OUT_EVERY == 0:
                rows.append((x_t, t, audio, guided))
        self.x_t, self.t, self.audio, self.target = (torch.cat(parts) for parts in zip(*rows))

    @torch.no_grad()
    def __call__(self, model: DuetDenoiser) -> float:
        was_training = model.training
        model.eval()
        pred = model(self.x_t, self.t, self.audio, torch.ones(len(self.t)))
        model.train(was_training)
        return float(((pred - self.target) ** 2).mean())


def distill(state: TrainState, pairs: list[TrainingPair], held_out: list[TrainingPair] | None, *, minutes: float,
            max_steps: int | None = None, checkpoint: Path | None = None, threads: int = 1,
            policy_fraction: float = 0.5, null_fraction: float = 0.2, log=print) -> TrainState:
    """Trains the student `state` against its teacher for `minutes` of wall time (or to max_steps);
    checkpoints every preset.checkpoint_minutes and at the end. Each step's rows: round(batch ·
    policy_fraction) on-policy, the rest data rows; each row is a null-audio row (target x0_u) with
    probability null_fraction."""
    torch.set_num_threads(threads)
    preset, model = state.preset, state.model
    schedule = GuidanceSchedule.from_dict(state.distillation)
    teacher = Teacher(load_teacher(state), schedule)
    alphas_np = cosine_alphas_cumprod(preset.train_steps)
    alphas = torch.tensor(alphas_np, dtype=torch.float32)
    n = state.normalizer

    def normalize(motion: np.ndarray, audio: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        return (torch.from_numpy(((motion - n.motion_mean) / n.motion_std).astype(np.float32)),
                torch.from_numpy(((audio - n.audio_mean) / n.audio_std).astype(np.float32)))

    policy_rows = round(preset.batch * policy_fraction)
    chains = Chains(policy_rows, pairs, teacher, normalize, alphas_np, np.random.default_rng([state.seed, 3, state.step]),
                    preset.mirror_prob) if policy_rows else None
    held_out_loss = HeldOutTrajectories(held_out, teacher, normalize, alphas_np, state.seed) if held_out else None

    def step_terms() -> dict[str, torch.Tensor]:
        rng = np.random.default_rng([state.seed, 4, state.step])
        data_rows = preset.batch - policy_rows
        motion, audio = normalize(*random_windows(pairs, data_rows, rng, preset.mirror_prob))
        t = torch.from_numpy(rng.integers(0, preset.train_steps, data_rows))
        x_t = q_sample(motion, t, torch.from_numpy(rng.standard_normal(motion.shape, dtype=np.float32)), alphas)
        guided, uncond = teacher(x_t, t, audio)
        if chains is not None:
            rows = chains.step()
            x_t, t, audio, guided, uncond = (torch.cat((a, b)) for a, b in zip((x_t, t, audio, guided, uncond), rows))
        keep = torch.from_numpy((rng.random(preset.batch) >= null_fraction).astype(np.float32))
        target = torch.where(keep[:, None, None] > 0, guided, uncond)
        return {"total": ((model(x_t, t, audio, keep) - target) ** 2).mean()}

    def held_out_point() -> dict[str, float]:
        return {"held_out_total": held_out_loss(model), "ema_held_out_total": held_out_loss(state.ema)}

    return run_optimiser_steps(
        state, step_terms, minutes=minutes, max_steps=max_steps, checkpoint=checkpoint, log=log,
        describe=lambda point: f"distillation mse {point['total']:.4f}",
        held_out=held_out_point if held_out_loss is not None else None)

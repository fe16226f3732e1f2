"""Training loop: random 150-frame windows of paired motion + audio features, canonicalised at their
frame 0 (docs/contracts.md §3), normalised with training-split statistics, denoised from a uniformly
drawn diffusion step with condition dropout (classifier-free guidance).

A checkpoint describes itself (weights, their moving average, optimiser, preset, feature set,
normaliser, step, elapsed minutes, loss history), so `--resume` continues a run and `export` needs
nothing else. Window draws are seeded per step, so a resumed run draws the same windows a straight
run would have.
"""

from __future__ import annotations

import copy
import hashlib
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from .constants import (
    CONTACT, CONTACT_JOINTS, DIMS_PER_DANCER, FPS, N_JOINTS, PAIR_DIMS, PARENTS, POS, ROT, VEL, WINDOW_FRAMES,
    feature_dims,
)
from .diffusion import cosine_alphas_cumprod, q_sample
from .losses import diffusion_losses
from .model import DuetDenoiser
from .presets import Preset
from .representation import canonicalize, mirror_pair
from .sampler import Normalizer
from .skeleton import load_skeleton_offsets

STD_FLOOR = 1e-3  # channels that barely vary (contacts of a rarely lifted foot) would blow up x/std
NORMALIZER_WINDOWS = 2000  # random windows the mean/std are estimated on
SKELETON_JSON = Path(__file__).resolve().parents[2] / "data" / "skeleton.json"  # the data pipeline's
# Marks a checkpoint of TrainState.save_slim (EMA in half precision, no optimiser state).
SLIM_FORMAT = "slim_ema_half"
DEFAULT_DATASET = Path(__file__).resolve().parents[2] / "data" / "build" / "duodance-salsa-v1.npz"


@dataclass
class TrainingPair:
    """One take at one tempo: world motion (T, 524) at 30 fps and its audio features (T', A)."""

    take: str
    motion: np.ndarray
    features: np.ndarray


def compose_features(features: dict[str, np.ndarray], feature_set: str) -> np.ndarray:
    """Concatenates named feature blocks in the order of the set's name (`mel+rhythm` = mel first)."""
    missing = [name for name in feature_set.split("+") if name not in features]
    if missing:
        raise ValueError(f"the dataset has no {missing} features (built with --skip-features?)")
    return np.concatenate([features[name] for name in feature_set.split("+")], axis=-1).astype(np.float32)


def load_pairs(dataset_path: Path, feature_set: str) -> tuple[list[TrainingPair], list[TrainingPair], str]:
    """The data pipeline's dataset (dataset.load_dataset) → (train pairs, test pairs, checksum of the
    train pairs' arrays). The checksum is of the content, not of the .npz file: np.savez stamps zip
    members with the build time, so a rebuilt but identical dataset must still let `--resume` go on."""
    from .dataset import load_dataset

    data = load_dataset(dataset_path)
    splits = [
        [TrainingPair(f"{p.take}@{p.tempo_bpm:g}", p.motion, compose_features(p.features, feature_set)) for p in data.split(name)]
        for name in ("train", "test")
    ]
    return splits[0], splits[1], array_checksum(splits[0])


def array_checksum(pairs: list[TrainingPair]) -> str:
    """sha256 over the pairs' names and arrays in order: what a resumed run must see unchanged."""
    digest = hashlib.sha256()
    for pair in pairs:
        digest.update(pair.take.encode())
        digest.update(np.ascontiguousarray(pair.motion).tobytes())
        digest.update(np.ascontiguousarray(pair.features).tobytes())
    return digest.hexdigest()


def synthetic_pairs(takes: int, frames: int, audio_dims: int, seed: int = 0) -> list[TrainingPair]:
    """Stand-in data with the real shapes: the lead skeleton of skeleton.json in its rest pose,
    two dancers facing each other 0.7 m apart, stepping to a pulse whose tempo varies per take;
    the "audio" is that pulse's phase plus noise. Identity local rotations (positions do the work).
    Good for shapes, normalisation, tests and a loss that can fall; not a dance."""
    rng = np.random.default_rng(seed)
    offsets = load_skeleton_offsets(SKELETON_JSON)["lead"]
    rest = np.zeros((N_JOINTS, 3))
    for j, parent in enumerate(PARENTS):
        rest[j] = offsets[j] + (rest[parent] if parent >= 0 else 0)
    pairs = []
    for take in range(takes):
        bpm = rng.uniform(90, 180)
        phase = 2 * np.pi * bpm / 60 * np.arange(frames) / FPS  # (T,) radians, one beat per 2π
        heading = 0.3 * np.sin(phase / 8) + rng.uniform(-np.pi, np.pi)
        motion = np.zeros((frames, PAIR_DIMS), np.float32)
        for d, (offset, turn) in enumerate(((0.0, 0.0), (0.7, np.pi))):
            joints = np.repeat(rest[None], frames, axis=0)  # (T, 22, 3)
            joints[:, [7, 10], 2] += 0.15 * np.sin(phase)[:, None]  # left foot steps forward and back
            joints[:, [8, 11], 2] -= 0.15 * np.sin(phase)[:, None]
            joints[:, :, 1] += 0.02 * np.cos(2 * phase)[:, None]  # bounce twice per beat
            h = heading + turn
            c, s = np.cos(h), np.sin(h)
            x, z = joints[..., 0].copy(), joints[..., 2].copy()
            joints[..., 0] = c[:, None] * x + s[:, None] * z
            joints[..., 2] = -s[:, None] * x + c[:, None] * z
            forward = np.stack((np.sin(heading), np.zeros(frames), np.cos(heading)), -1)  # the lead's
            joints += (offset * forward + 0.2 * np.stack((np.sin(phase / 16), 0 * phase, np.cos(phase / 16) - 1), -1))[:, None]
            velocity = np.diff(joints, axis=0, append=joints[-1:] * 2 - joints[-2:-1])
            dancer = motion[:, d * DIMS_PER_DANCER : (d + 1) * DIMS_PER_DANCER]
            dancer[:, POS] = joints.reshape(frames, -1)
            dancer[:, VEL] = velocity.reshape(frames, -1)
            dancer[:, ROT] = np.tile([1, 0, 0, 0, 1, 0], N_JOINTS - 1)
            dancer[:, CONTACT] = (np.linalg.norm(velocity[:, CONTACT_JOINTS], axis=-1) < 0.01).astype(np.float32)
        features = rng.standard_normal((frames, audio_dims)).astype(np.float32) * 0.1
        features[:, 0], features[:, 1] = np.sin(phase), np.cos(phase)
        pairs.append(TrainingPair(f"synthetic-{take:02d}", motion, features))
    return pairs


# ----------------------------------------------------------------------------------------------
# Windows and normalisation


def random_windows(pairs: list[TrainingPair], count: int, rng: np.random.Generator, mirror_prob: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """count random windows → motion (count, 150, 524) canonicalised at frame 0, audio (count, 150, A).
    With probability mirror_prob a window is mirrored left/right first (roles kept)."""
    usable = [p for p in pairs if min(len(p.motion), len(p.features)) >= WINDOW_FRAMES]
    if not usable:
        raise ValueError(f"no take has {WINDOW_FRAMES} frames of both motion and features")
    weights = np.array([min(len(p.motion), len(p.features)) - WINDOW_FRAMES + 1 for p in usable], float)
    motion, audio = [], []
    for index in rng.choice(len(usable), size=count, p=weights / weights.sum()):
        pair = usable[index]
        start = int(rng.integers(0, weights[index]))
        window = pair.motion[start : start + WINDOW_FRAMES]
        if rng.random() < mirror_prob:
            window = mirror_pair(window)
        motion.append(canonicalize(window, 0))
        audio.append(pair.features[start : start + WINDOW_FRAMES])
    return np.stack(motion).astype(np.float32), np.stack(audio).astype(np.float32)


def fit_normalizer(pairs: list[TrainingPair], seed: int, windows: int = NORMALIZER_WINDOWS) -> Normalizer:
    """Per-channel mean/std over random canonical training windows (std floored at STD_FLOOR)."""
    motion, audio = random_windows(pairs, windows, np.random.default_rng(seed))
    motion, audio = motion.reshape(-1, PAIR_DIMS).astype(np.float64), audio.reshape(-1, audio.shape[-1]).astype(np.float64)
    return Normalizer(
        motion.mean(0), np.maximum(motion.std(0), STD_FLOOR), audio.mean(0), np.maximum(audio.std(0), STD_FLOOR)
    )


# ----------------------------------------------------------------------------------------------
# Checkpoints and the loop


@dataclass
class TrainState:
    """Everything a run needs to continue or to be exported; `save`/`load` round-trip it."""

    model: DuetDenoiser
    optimizer: torch.optim.Optimizer
    preset: Preset
    feature_set: str
    normalizer: Normalizer
    dataset: str
    dataset_sha256: str
    step: int = 0
    minutes: float = 0.0
    history: list[dict] | None = None
    seed: int = 0
    # EMA of model's weights (preset.ema_decay) and the steps it has averaged; a checkpoint saved
    # before EMA existed starts one from its weights when resumed (ema_steps 0, ema None).
    ema: DuetDenoiser | None = None
    ema_steps: int = 0
    # How `ema` came to be when it is not one run's moving average (an average of two runs' EMAs,
    # tools/average_checkpoints.py): what the manifest calls the exported weights. Cleared by the
    # next averaged step, after which the EMA is again this run's.
    weights_note: str = ""
    # A guidance-distilled student (distill.py): its teacher (path, content sha256, step) and the
    # guidance schedule it learns to reproduce; None for a model trained on data alone.
    distillation: dict | None = None
    # The checkpoint this run started from on other data (`train --fine-tune`): its file name,
    # content sha256, step and dataset checksum; None for a run trained on one dataset throughout.
    fine_tuned_from: dict | None = None

    def __post_init__(self):
        if self.ema is None:
            self.ema = copy.deepcopy(self.model).eval().requires_grad_(False)

    def update_ema(self) -> None:
        """ema ← d·ema + (1 − d)·weights with d = min(ema_decay, (1 + n) / (10 + n)) after n
        averaged steps: the warm-up lets a fresh average leave its starting point quickly."""
        decay = min(self.preset.ema_decay, (1 + self.ema_steps) / (10 + self.ema_steps))
        with torch.no_grad():
            for averaged, current in zip(self.ema.parameters(), self.model.parameters()):
                averaged.lerp_(current, 1 - decay)
            for averaged, current in zip(self.ema.buffers(), self.model.buffers()):
                averaged.copy_(current)
        self.ema_steps += 1
        self.weights_note = ""

    def exported_weights(self, raw: bool = False) -> tuple[DuetDenoiser, str]:
        """What export ships, and how the manifest names it: the moving average once it has
        averaged a step, else (or with raw) the weights of the last step."""
        if raw or not (self.ema_steps or self.weights_note):
            return self.model, "last step"
        return self.ema, self.weights_note or f"EMA {self.preset.ema_decay:g} over the last {self.ema_steps} steps"

    def _metadata(self) -> dict:
        return {
            "preset": self.preset.to_dict(), "feature_set": self.feature_set,
            "normalizer": {k: getattr(self.normalizer, k).tolist() for k in ("motion_mean", "motion_std", "audio_mean", "audio_std")},
            "dataset": self.dataset, "dataset_sha256": self.dataset_sha256,
            "step": self.step, "minutes": self.minutes, "history": self.history, "seed": self.seed,
            "ema_steps": self.ema_steps, "weights_note": self.weights_note,
            "distillation": self.distillation, "fine_tuned_from": self.fine_tuned_from,
        }

    def save(self, path: Path) -> None:
        """The whole state (weights, EMA, AdamW moments): what a run writes as it goes, so that it
        resumes exactly. About 39 MB for the default; commit :meth:`save_slim` instead."""
        self._write({"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                     "ema": self.ema.state_dict(), **self._metadata()}, path)

    def save_slim(self, path: Path) -> None:
        """What the repository keeps of a run (checkpoints/README.md, "Weights policy"): the EMA
        weights in half precision and the metadata, about a ninth of :meth:`save`. Resuming it
        starts from the EMA as the weights with fresh AdamW moments (:meth:`load`)."""
        half = {k: v.half() if v.is_floating_point() else v for k, v in self.ema.state_dict().items()}
        self._write({SLIM_FORMAT: True, "ema_half": half, **self._metadata()}, path)

    @staticmethod
    def _write(payload: dict, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        torch.save(payload, tmp)
        tmp.replace(path)  # a crash mid-write never leaves a truncated checkpoint

    @staticmethod
    def load(path: Path) -> "TrainState":
        """A checkpoint of :meth:`save` (resumes exactly) or of :meth:`save_slim` (its EMA becomes
        the weights and the EMA, in single precision; the optimiser starts with zero moments)."""
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
        preset = Preset.from_dict(ckpt["preset"])
        model = DuetDenoiser(preset, feature_dims(ckpt["feature_set"]))
        ema = None
        if ckpt.get(SLIM_FORMAT):
            model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in ckpt["ema_half"].items()})
            ema = copy.deepcopy(model).eval().requires_grad_(False)
            optimizer = make_optimizer(model, preset)
        else:
            model.load_state_dict(ckpt["model"])
            optimizer = make_optimizer(model, preset)
            optimizer.load_state_dict(ckpt["optimizer"])
            if "ema" in ckpt:
                ema = DuetDenoiser(preset, feature_dims(ckpt["feature_set"])).eval().requires_grad_(False)
                ema.load_state_dict(ckpt["ema"])
        for group in optimizer.param_groups:  # the preset's rate, not the one saved with the moments
            group["lr"] = preset.lr_at(ckpt["step"])
        n = ckpt["normalizer"]
        return TrainState(
            model, optimizer, preset, ckpt["feature_set"],
            Normalizer(*(np.asarray(n[k]) for k in ("motion_mean", "motion_std", "audio_mean", "audio_std"))),
            ckpt["dataset"], ckpt["dataset_sha256"], ckpt["step"], ckpt["minutes"], ckpt["history"], ckpt["seed"],
            ema, ckpt.get("ema_steps", 0), ckpt.get("weights_note", ""), ckpt.get("distillation"),
            ckpt.get("fine_tuned_from"),
        )


def _shared_minutes(a: TrainState, b: TrainState) -> float:
    """Minutes at the last loss-history point the two runs have in common (their branch point)."""
    common = [x["minutes"] for x, y in zip(a.history or [], b.history or []) if x == y]
    return common[-1] if common else 0.0


def average_states(a: TrainState, b: TrainState, weight_of_a: float, note: str) -> TrainState:
    """Two runs branched from one checkpoint and trained with different loss weights, averaged
    tensor by tensor (tools/average_checkpoints.py): a with its weights and EMA set to
    `weight_of_a·a + (1 − weight_of_a)·b`, its minutes the compute of both runs and `note` as its
    weights_note. Refuses runs that cannot have branched from one checkpoint (architecture,
    features, normaliser or data differ)."""
    if not 0.0 <= weight_of_a <= 1.0:
        raise ValueError(f"the weight of A must be in [0, 1], not {weight_of_a}")
    if (a.feature_set, a.dataset_sha256) != (b.feature_set, b.dataset_sha256):
        raise ValueError("the two checkpoints were trained on different features or data")
    if a.preset.with_loss_weights(asdict(b.preset.losses)) != b.preset:
        raise ValueError("the two presets differ in more than their loss weights")
    if not all(np.array_equal(getattr(a.normalizer, f.name), getattr(b.normalizer, f.name))
               for f in fields(a.normalizer)):
        raise ValueError("the two checkpoints have different normalisers")

    def mix(into: torch.nn.Module, other: torch.nn.Module) -> None:
        other_state = other.state_dict()
        with torch.no_grad():
            for name, tensor in into.state_dict().items():
                if tensor.is_floating_point():
                    tensor.copy_(weight_of_a * tensor + (1 - weight_of_a) * other_state[name])

    mix(a.model, b.model)
    mix(a.ema, b.ema)
    a.minutes = a.minutes + b.minutes - _shared_minutes(a, b)
    a.weights_note = note
    return a


def make_optimizer(model: DuetDenoiser, preset: Preset) -> torch.optim.Optimizer:
    return torch.optim.AdamW(model.parameters(), lr=preset.lr, weight_decay=preset.weight_decay)


def new_state(preset: Preset, feature_set: str, pairs: list[TrainingPair], dataset: str, dataset_sha256: str, seed: int,
              normalizer_windows: int = NORMALIZER_WINDOWS) -> TrainState:
    torch.manual_seed(seed)
    model = DuetDenoiser(preset, feature_dims(feature_set))
    return TrainState(
        model, make_optimizer(model, preset), preset, feature_set, fit_normalizer(pairs, seed, normalizer_windows),
        dataset, dataset_sha256, history=[], seed=seed,
    )


HELD_OUT_WINDOWS = 32  # fixed held-out windows (with fixed steps and noise) scored at every log point


class HeldOutLoss:
    """The loss on a fixed batch of held-out windows, timesteps, noise and audio masks, so points of
    the curve are comparable across steps and across resumed sessions."""

    def __init__(self, pairs: list[TrainingPair], state: TrainState, alphas: torch.Tensor):
        rng = np.random.default_rng([state.seed, 1_000_000_007])
        motion, audio = random_windows(pairs, HELD_OUT_WINDOWS, rng)
        n = state.normalizer
        self.x0 = torch.from_numpy(((motion - n.motion_mean) / n.motion_std).astype(np.float32))  # (32, 150, 524)
        self.audio = torch.from_numpy(((audio - n.audio_mean) / n.audio_std).astype(np.float32))  # (32, 150, A)
        self.timestep = torch.from_numpy(rng.integers(0, state.preset.train_steps, HELD_OUT_WINDOWS))
        noise = torch.from_numpy(rng.standard_normal(self.x0.shape, dtype=np.float32))
        self.x_t = q_sample(self.x0, self.timestep, noise, alphas)
        self.audio_mask = torch.ones(HELD_OUT_WINDOWS)

    def __call__(self, state: TrainState, mean: torch.Tensor, std: torch.Tensor) -> dict[str, float]:
        """held_out_*: the current weights; ema_held_out_*: their moving average (what export ships)."""
        state.model.eval()
        point = {}
        with torch.no_grad():
            for prefix, model in (("", state.model), ("ema_", state.ema)):
                pred = model(self.x_t, self.timestep, self.audio, self.audio_mask)
                terms = diffusion_losses(pred, self.x0, self.timestep, mean, std, state.preset.losses,
                                         state.preset.geometric_max_t, state.preset.joint_affinity_max_t)
                point.update({f"{prefix}held_out_total": float(terms["total"]), f"{prefix}held_out_simple": float(terms["simple"])})
        state.model.train()
        return point


def run_optimiser_steps(state: TrainState, step_terms: Callable[[], dict[str, torch.Tensor]], *, minutes: float,
                        max_steps: int | None, checkpoint: Path | None, log: Callable[[str], None],
                        describe: Callable[[dict], str], held_out: Callable[[], dict[str, float]] | None = None,
                        ) -> TrainState:
    """The optimiser loop of :func:`train` and :func:`distill.distill`: until `minutes` of wall time
    (this session) or `max_steps` total steps (default: the preset's), each step minimises
    `step_terms()["total"]` (the step's loss terms, drawn and computed by the caller), clips the
    gradient, steps the optimiser and the moving average and adds the elapsed minutes to the
    state's. Every preset.log_every steps (and after the first) the terms, and `held_out()`'s
    losses if given, are added to the history and logged as `describe(point)`; the state is saved
    to `checkpoint` every preset.checkpoint_minutes of wall time and at the end."""
    preset, model = state.preset, state.model
    max_steps = preset.max_steps if max_steps is None else max_steps
    model.train()
    started = last_save = time.monotonic()
    deadline, session_start_minutes = started + 60 * minutes, state.minutes
    while state.step < max_steps and time.monotonic() < deadline:
        terms = step_terms()
        state.optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), preset.grad_clip)
        state.optimizer.step()
        state.update_ema()
        state.step += 1
        state.minutes = session_start_minutes + (time.monotonic() - started) / 60
        if state.step % preset.log_every == 0 or state.step == 1:
            point = {"step": state.step, "minutes": round(state.minutes, 3), **{k: float(v.detach()) for k, v in terms.items()}}
            if held_out is not None:
                point.update(held_out())
            state.history.append(point)
            held = f" held-out {point['held_out_total']:.4f} (ema {point['ema_held_out_total']:.4f})" if held_out is not None else ""
            log(f"step {state.step} {describe(point)}{held} ({state.minutes:.1f} min)")
        if checkpoint is not None and time.monotonic() - last_save > 60 * preset.checkpoint_minutes:
            state.save(checkpoint)
            last_save = time.monotonic()
    if checkpoint is not None:
        state.save(checkpoint)
    model.eval()
    return state


def train(state: TrainState, pairs: list[TrainingPair], *, minutes: float, max_steps: int | None = None,
          checkpoint: Path | None = None, threads: int = 2, held_out: list[TrainingPair] | None = None,
          log=print) -> TrainState:
    """Runs until `minutes` of wall time (this session) or `max_steps` total steps; checkpoints
    every preset.checkpoint_minutes of wall time and at the end. With `held_out` pairs (the test
    split), every log point also records the loss on a fixed held-out batch."""
    torch.set_num_threads(threads)
    preset, model = state.preset, state.model
    alphas = torch.tensor(cosine_alphas_cumprod(preset.train_steps), dtype=torch.float32)
    n = state.normalizer
    m_mean, m_std = torch.tensor(n.motion_mean, dtype=torch.float32), torch.tensor(n.motion_std, dtype=torch.float32)
    a_mean, a_std = torch.tensor(n.audio_mean, dtype=torch.float32), torch.tensor(n.audio_std, dtype=torch.float32)
    held_out_loss = HeldOutLoss(held_out, state, alphas) if held_out else None

    def step_terms() -> dict[str, torch.Tensor]:
        rng = np.random.default_rng([state.seed, state.step])  # per-step seed: resumable draws
        motion, audio = random_windows(pairs, preset.batch, rng, preset.mirror_prob)
        x0 = (torch.from_numpy(motion) - m_mean) / m_std  # (B, 150, 524)
        audio = (torch.from_numpy(audio) - a_mean) / a_std  # (B, 150, A)
        timestep = torch.from_numpy(rng.integers(0, preset.train_steps, preset.batch))
        noise = torch.from_numpy(rng.standard_normal(x0.shape, dtype=np.float32))
        audio_mask = torch.from_numpy((rng.random(preset.batch) >= preset.cond_drop).astype(np.float32))
        x_t = q_sample(x0, timestep, noise, alphas)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=preset.bf16):
            pred = model(x_t, timestep, audio, audio_mask)
        terms = diffusion_losses(pred, x0, timestep, m_mean, m_std, preset.losses, preset.geometric_max_t,
                                 preset.joint_affinity_max_t)
        for group in state.optimizer.param_groups:
            group["lr"] = preset.lr_at(state.step)
        return terms

    return run_optimiser_steps(
        state, step_terms, minutes=minutes, max_steps=max_steps, checkpoint=checkpoint, log=log,
        describe=lambda point: f"total {point['total']:.4f} simple {point['simple']:.4f}",
        held_out=(lambda: held_out_loss(state, m_mean, m_std)) if held_out_loss is not None else None)


def plot_loss(history: list[dict], path: Path) -> None:
    """Loss curve PNG: total and simple terms (training batch; held-out dashed, for the weights and
    their moving average) per step, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    for key in ("total", "simple", "held_out_total", "held_out_simple", "ema_held_out_total"):
        points = [(h["step"], h[key]) for h in history if key in h]
        if points:
            ax.plot(*zip(*points), label=key.replace("_", " "), linestyle="--" if "held" in key else "-")
    ax.set_xlabel("optimiser step")
    ax.set_ylabel("loss")
    ax.set_yscale("log")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


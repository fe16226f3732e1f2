"""Where does the generated motion lose its energy? Joint speed and acceleration of real held-out
windows against the same windows' DDIM samples from pure noise, from the real motion noised to a
step (SDEdit starts: how much the denoising chain below that step keeps) and the one-shot x0
prediction of the noised real motion; then what the evaluation's FID_k makes of lost energy: the
real held-out clips of EVALUATION.md with their motion scaled about its per-clip mean. Prints two
Markdown tables (benchmarks/inference.md, "Where the energy goes").

    cd model-export && PYTHONPATH=src OMP_NUM_THREADS=2 .venv/bin/python tools/energy_trace.py \\
        checkpoints/salsa-mel-rhythm.pt --windows 12 --steps 30 --guidance 3.5

Speeds are mean joint speed over both dancers, m/s, split into the root (pelvis travel and sway)
and the limbs relative to the root; acceleration is `metrics.mean_joint_acceleration` (m/s²), the
evaluation's smoothness measure. The windows are random 5-s windows of the test split (fixed
seed), their own music; the noise is seeded, so two checkpoints are compared on the same inputs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from duodance_train import metrics
from duodance_train.constants import DIMS_PER_DANCER, FPS
from duodance_train.dataset import load_dataset
from duodance_train.diffusion import alpha_at, cosine_alphas_cumprod, ddim_step, ddim_timesteps
from duodance_train.evaluate import FULL
from duodance_train.evaluation_scoring import Clip, ClipFeatures, Performance, cut_clips
from duodance_train.evaluation_songs import held_out_songs, training_clips
from duodance_train.metrics import mean_joint_acceleration
from duodance_train.representation import positions_of
from duodance_train.train import DEFAULT_DATASET, TrainState, load_pairs, random_windows


def energy(world: np.ndarray) -> tuple[float, float, float, float]:
    """world: (N, 150, 524) denormalised → (joint speed, root speed, limb speed, acceleration)."""
    couple = np.stack([positions_of(world[..., :DIMS_PER_DANCER]), positions_of(world[..., DIMS_PER_DANCER:])])
    root = couple[..., :1, :]  # (2, N, 150, 1, 3)
    speed = lambda p: float(np.linalg.norm(np.diff(p, axis=-3), axis=-1).mean() * FPS)  # m/frame → m/s
    return speed(couple), speed(root), speed(couple - root), mean_joint_acceleration(couple)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--dataset", type=Path, default=DEFAULT_DATASET)
    parser.add_argument("--windows", type=int, default=12)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--guidance", type=float, default=3.5)
    parser.add_argument("--starts", default="100,300,600,900", help="SDEdit start steps (≤ 999)")
    parser.add_argument("--one-shot", default="10,150,500,900", help="steps of the one-shot x0 predictions")
    parser.add_argument("--fid-scales", default="1,0.8,0.65,0.55", help="amplitude scales of the FID_k table")
    parser.add_argument("--raw-weights", action="store_true", help="the last step's weights, not the moving average")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    state = TrainState.load(args.checkpoint)
    model, weights = state.exported_weights(raw=args.raw_weights)
    model.eval()
    n = state.normalizer
    _, test, _ = load_pairs(args.dataset, state.feature_set)
    motion, audio = random_windows(test, args.windows, np.random.default_rng(0))
    x0_real = (motion - n.motion_mean) / n.motion_std
    audio_t = torch.from_numpy(((audio - n.audio_mean) / n.audio_std).astype(np.float32))
    alphas = cosine_alphas_cumprod(state.preset.train_steps)
    noise = np.random.default_rng(1).standard_normal(x0_real.shape)
    on, off = torch.ones(args.windows), torch.zeros(args.windows)

    def guided_x0(x_t: np.ndarray, t: int) -> np.ndarray:
        x, timestep = torch.from_numpy(x_t.astype(np.float32)), torch.full((args.windows,), t)
        with torch.no_grad():
            conditional, unconditional = model(x, timestep, audio_t, on), model(x, timestep, audio_t, off)
        return (unconditional + args.guidance * (conditional - unconditional)).numpy().astype(np.float64)

    def noised(t: int) -> np.ndarray:
        a = alpha_at(alphas, t)
        return np.sqrt(a) * x0_real + np.sqrt(1 - a) * noise

    def ddim_from(start: int | None) -> np.ndarray:
        """DDIM from pure noise (start None) or from the real windows noised to the last schedule
        step ≤ start."""
        times = ddim_timesteps(args.steps, state.preset.train_steps)
        first = args.steps if start is None else max(j for j in range(args.steps + 1) if times[j] <= start)
        x_t = noise.copy() if start is None else noised(times[first])
        for j in range(first, 0, -1):
            x0 = guided_x0(x_t, times[j])
            x_t = ddim_step(x_t, x0, alpha_at(alphas, times[j]), alpha_at(alphas, times[j - 1]), 0.0, None)
        return x_t

    world = lambda x: x * n.motion_std + n.motion_mean
    rows = [("real held-out windows", energy(motion))]
    rows.append((f"DDIM {args.steps} steps from noise", energy(world(ddim_from(None)))))
    for start in (int(s) for s in args.starts.split(",")):
        rows.append((f"DDIM from the real motion noised to t = {start}", energy(world(ddim_from(start)))))
    for t in (int(s) for s in args.one_shot.split(",")):
        rows.append((f"one-shot x0 at t = {t}", energy(world(guided_x0(noised(t), t)))))

    real = rows[0][1]
    print(f"checkpoint `{args.checkpoint.name}` step {state.step} ({weights}), guidance {args.guidance:g}, "
          f"{args.windows} windows\n")
    print("| row | joint speed m/s | root | limbs | accel m/s² | speed / real |")
    print("|---|---|---|---|---|---|")
    for label, (speed, root, limbs, accel) in rows:
        print(f"| {label} | {speed:.3f} | {root:.3f} | {limbs:.3f} | {accel:.2f} | {speed / real[0]:.2f} |")
    print()
    fid_of_scaled_real_clips(args.dataset, state.feature_set, [float(s) for s in args.fid_scales.split(",")])


def fid_of_scaled_real_clips(dataset_path: Path, feature_set: str, scales: list[float]) -> None:
    """The held-out table's real clips (evaluate's songs, cut to its 10 s) with every joint's
    motion scaled about the clip's mean position by s: speed and acceleration × s, the timing
    untouched. Scored like the model rows, against the same training reference."""
    dataset, plan = load_dataset(dataset_path), FULL
    reference = ClipFeatures.of(training_clips(dataset, plan["reference_clips"]))
    songs = held_out_songs(dataset, feature_set, plan["held_out_songs"], plan["song_seconds"])
    frames = round(plan["song_seconds"] * FPS)
    clips = [clip for song in songs for clip in cut_clips(
        Performance(song.name, song.real_motion[:frames], song.beats_s, "real"))]
    print(f"{len(clips)} real held-out clips, FID against {len(reference.kinetic) // 2} training clips\n")
    print("| amplitude scale | FID_k | Div_k | FID_g | accel m/s² |")
    print("|---|---|---|---|---|")
    for scale in scales:
        scaled = []
        for clip in clips:
            mean = clip.couple.mean(axis=1, keepdims=True)  # (2, 1, 22, 3)
            scaled.append(Clip(clip.performance, clip.start_frame, mean + scale * (clip.couple - mean), clip.beat_frames))
        features = ClipFeatures.of(scaled)
        kinetic = metrics.distribution_scores(reference.kinetic, features.kinetic)
        geometric = metrics.distribution_scores(reference.geometric, features.geometric)
        accel = np.mean([metrics.mean_joint_acceleration(c.couple) for c in scaled])
        print(f"| {scale:g} | {kinetic.fid:.1f} | {kinetic.diversity:.2f} | {geometric.fid:.1f} | {accel:.2f} |")


if __name__ == "__main__":
    main()

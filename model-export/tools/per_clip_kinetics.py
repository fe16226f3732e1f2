"""Per-clip Bailando kinetic features of the evaluation's held-out songs, for one sampler variant,
and a comparison of two such files (benchmarks/inference.md, "The report draw for the other
spacings"): does a variant shift every clip, or do a few clips blow up?

    cd model-export/src
    PYTHONPATH=. ../.venv/bin/python ../tools/per_clip_kinetics.py run VARIANT MODEL_DIR OUT.json   # VARIANT: uniform or one of eval_sampler_variant.py's
    PYTHONPATH=. ../.venv/bin/python ../tools/per_clip_kinetics.py compare BASE.json OTHER.json

The noises are the report's (seeds 0 and 1 of every song), guidance 3.5, 30 steps.
"""

import json
import sys

import numpy as np

import duodance_train.sampler as sampler
from duodance_train import evaluate as ev
from duodance_train import metrics
from duodance_train.dataset import DEFAULT_OUT, load_dataset
from duodance_train.evaluation_scoring import Performance, cut_clips
from duodance_train.evaluation_songs import held_out_songs, trim_song
from eval_sampler_variant import dpm_solver_2m_step, spaced_timesteps

GUIDANCE, STEPS, SEEDS = 3.5, 30, (0, 1)


def run(variant: str, model_dir: str, out: str) -> None:
    if variant == "dpm++2m":
        sampler.ddim_step = dpm_solver_2m_step()
    elif variant != "uniform":
        sampler.ddim_timesteps = spaced_timesteps(variant)
    model = sampler.ModelDir.open(model_dir, threads=1)
    dataset = load_dataset(DEFAULT_OUT / "duodance-salsa-v1.npz")
    songs = held_out_songs(dataset, model.manifest["features"]["set"], ev.FULL["held_out_songs"],
                           ev.FULL["song_seconds"])
    rows = []
    for index, song in enumerate(trim_song(s, ev.FULL["song_seconds"]) for s in songs):
        for seed in SEEDS:
            motion = ev.generate(model, song, ev.noise_seed_of(index, seed), GUIDANCE, STEPS)
            for clip in cut_clips(Performance(song.name, motion, song.beats_s, song.source)):
                rows.append(dict(song=song.name, seed=seed, start=clip.start_frame,
                                 kinetic=[metrics.kinetic_features(d).tolist() for d in clip.couple]))
        print(f"{index + 1}/{len(songs)} {song.name}", file=sys.stderr, flush=True)
    with open(out, "w") as f:
        json.dump(rows, f)


def compare(base_path: str, other_path: str) -> None:
    with open(base_path) as f:
        base = json.load(f)
    with open(other_path) as f:
        other = json.load(f)
    keys = [(r["song"], r["seed"], r["start"]) for r in base]
    if keys != [(r["song"], r["seed"], r["start"]) for r in other]:
        sys.exit("the two files do not hold the same clips")
    energy = np.array([np.mean(b["kinetic"]) / np.mean(a["kinetic"]) for a, b in zip(base, other)])
    peak = np.array([np.max(b["kinetic"]) / np.max(a["kinetic"]) for a, b in zip(base, other)])
    for name, ratio in (("mean kinetic feature", energy), ("largest kinetic feature", peak)):
        p10, p50, p90 = np.percentile(ratio, [10, 50, 90])
        print(f"{name}, other / base over {len(ratio)} clips: min {ratio.min():.2f}, "
              f"10% {p10:.2f}, median {p50:.2f}, 90% {p90:.2f}, max {ratio.max():.2f}; "
              f"within 1.2×: {np.mean(ratio <= 1.2):.0%}")


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "run":
        run(*sys.argv[2:])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        compare(*sys.argv[2:])
    else:
        sys.exit(__doc__)

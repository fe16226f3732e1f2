"""One command that measures a model honestly and writes ``EVALUATION.md``.

    python -m duodance_train.evaluate ../server/models/salsa-mel            # full (~10 min)
    python -m duodance_train.evaluate ../server/models/salsa-mel --quick    # seconds, for tests

What it does:
1. **Real motion** — the dataset's held-out test takes (real motion on the music the data
   pipeline paired it with) are the ceiling of every metric; its training takes are the reference
   set of FID (so the ground-truth FID row is "test vs train", as in the thesis).
2. **Generation** — the model dances (through the reference sampler, i.e. the exported ONNX graph
   in onnxruntime) to (a) the test takes' music and (b) music it never heard: synthesised songs at
   tempos inside and between the training tempos (90–180 bpm, seeds not used in training) and
   real test-split tracks. Controls: no music (guidance 0 = the unconditional row only: the learned
   null audio, ``audio_mask = 0``), the manifest's guidance and variants of it, and shuffled music
   (every clip scored against another clip's music).
3. **Scores** — every row is cut into 5-second clips and scored by the same code
   (:mod:`metrics`, :mod:`motion_tempo`); the report puts the real-motion row beside each model row.

This module is the run: :class:`Settings` and the plans :data:`QUICK` / :data:`FULL`, generation
(:func:`generate`), :func:`run_evaluation` (every row, table and cross-row score of the report)
and the command line. The songs come from :mod:`evaluation_songs`, the scores from
:mod:`evaluation_scoring` (which needs no model), the report from :mod:`evaluation_report`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from . import memorisation
from .constants import FPS
from .evaluation_scoring import (
    CLIP_FRAMES, Clip, ClipFeatures, EvaluationError, Performance, RowScores, clip_multimodality, couple_positions,
    RhythmChange, cut_clips, cut_couple, detector_ceiling, mean_joint_distance, rhythm_change, score_row,
)
from .evaluation_songs import (
    UNSEEN_TEMPOS_BPM, Song, cmu_take_clips, held_out_songs, real_test_clips, training_clips, trim_song,
    unseen_synthetic_songs,
)
from .sampler import EarlyGuidance, ModelDir, sample_song, seeded_noise, window_count

# ---------------------------------------------------------------------------------------------
# Generation
# ---------------------------------------------------------------------------------------------

NOISES_PER_SONG = 1_000  # noise seeds of song i: i · NOISES_PER_SONG + seed, seed < NOISES_PER_SONG


@dataclass(frozen=True)
class Settings:
    """How much to generate. The headline guidance is the first of ``guidances``; 0 is the
    no-music control (only the unconditional row counts: the learned null audio)."""

    steps: int
    guidances: tuple[float, ...]
    seeds: int  # samples per song at the headline guidance (≥ 2 gives multimodality)
    song_seconds: float  # each song is cut to this length before generation
    # first noise of every song: choosing between models (weights, guidance) on noises ≥ the
    # seeds of the reported run keeps the reported numbers from being the draw the choice was made on
    noise_offset: int = 0

    def __post_init__(self):
        if (self.steps < 1 or self.noise_offset < 0 or not 1 <= self.seeds <= NOISES_PER_SONG - self.noise_offset
                or self.song_seconds * FPS < CLIP_FRAMES):
            raise EvaluationError(f"bad settings: {self}")


def noise_seed_of(song_index: int, seed: int) -> int:
    """The noise seed of a song's `seed`-th sample. Every song gets its own noises: with one noise
    for all songs, the no-music rows would be a single motion repeated (same noise, no music) and
    every row's diversity would reflect one draw. The guidances of one (song, seed) share it, which
    the conditioning test (same noise, with vs without music) needs. `seed` < NOISES_PER_SONG
    (checked by Settings)."""
    return song_index * NOISES_PER_SONG + seed


def generate(model: ModelDir, song: Song, seed: int, guidance: float, steps: int) -> np.ndarray:
    """The model's world motion [F, 524] for a song, from seeded noise (the same seed gives the
    same initial noise whatever the guidance, which the conditioning test relies on). The
    manifest's own guidance is sampled with the manifest's schedule (its early guidance), as the
    server samples a request that names no guidance; every other weight is one weight throughout,
    so the controls (1: conditional rows only, 0: no music) stay what they say."""
    sampler_defaults = model.manifest["sampler"]
    eta = float(sampler_defaults["eta"])
    early = EarlyGuidance.from_manifest(sampler_defaults) if guidance == float(sampler_defaults["guidance"]) else None
    noise, step_noise = seeded_noise(seed, window_count(len(song.features)), steps, eta)
    result = sample_song(model.denoiser, song.features, model.normalizer, model.alphas_cumprod,
                         steps=steps, guidance=guidance, eta=eta, noise=noise,
                         step_noise=step_noise, early_guidance=early)
    return result.motion


# ---------------------------------------------------------------------------------------------
# The evaluation
# ---------------------------------------------------------------------------------------------

REAL_LABEL = "real motion (test takes, their music)"
HELD_OUT_TABLE = "held-out takes' music"
ALL_TABLE = "all music"
NO_MUSIC_GUIDANCE = 0.0


def row_label(guidance: float) -> str:
    if guidance == NO_MUSIC_GUIDANCE:
        return "model, no music (audio_mask = 0)"
    return f"model, guidance {guidance:g}"


@dataclass
class Conditioning:
    """The thesis' test: how far the audio moves the motion, against how far the noise does.

    with_vs_without_m: same noise, headline guidance vs no music (mean per-joint distance, m);
    seed_to_seed_m: same music, headline guidance, two noises (the scale of "different")."""

    with_vs_without_m: float
    seed_to_seed_m: float | None


@dataclass
class EvaluationResult:
    """Everything the report shows; ``generated`` keeps the motions for the frames picture."""

    model_name: str
    manifest: dict
    settings: Settings
    # HELD_OUT_TABLE, each unseen Song.source, ALL_TABLE → rows, the real-motion row first.
    tables: dict[str, list[RowScores]]
    multimodality: tuple[float, float] | None
    conditioning: Conditioning
    songs: list[Song]
    generated: dict[tuple[str, float, int], np.ndarray]  # (song, guidance, seed) → [F, 524]
    seconds: float
    # With a clean-up (``--cleanup``): the model rows are scored on the cleaned dances, and these
    # are ``duodance cleanup``'s reports of the headline guidance's first seed, one per song.
    cleanup_reports: list[dict] = field(default_factory=list)
    # With a clean-up: the headline guidance's first-seed clips of all music as the service serves
    # them without the clean-up (its decoding) → with it.
    cleanup_change: RhythmChange | None = None
    # With a training-clip library: nearest-training-clip distances of the held-out real clips,
    # then of the headline guidance's and the no-music row's clips (memorisation.py).
    memorisation: list[memorisation.NearestClipScores] = field(default_factory=list)



def run_evaluation(model: ModelDir, songs: list[Song], reference_clips: list[Clip],
                   settings: Settings, progress=print, cleanup=None,
                   training_library: np.ndarray | None = None) -> EvaluationResult:
    """Generates every (song, guidance, seed) and scores every row against the reference clips.

    songs: each with ``source``; songs carrying ``real_motion`` give the real-motion row.
    reference_clips: real training clips (the FID reference).
    cleanup: None, or (motion [F, 524], its :class:`Song`) → :class:`audio_cli.CleanupResult` (e.g.
    :func:`audio_cli.cleanup` with the song's music beats for its beat sync): the model rows then
    score the served dances (beat sync, then the clean-up), and the result's
    ``cleanup_change`` compares them with the same dances decoded but not cleaned.
    training_library: None, or :func:`memorisation.clip_library` of the training split: adds the
    memorisation check."""
    import time

    started = time.perf_counter()
    songs = [trim_song(s, settings.song_seconds) for s in songs]
    real_songs = [s for s in songs if s.real_motion is not None]
    if not real_songs:
        raise EvaluationError("no song carries real motion: the ground-truth row needs test takes")
    reference = ClipFeatures.of(reference_clips)
    headline = settings.guidances[0]

    generated: dict[tuple[str, float, int], np.ndarray] = {}
    cleaned: dict[tuple[str, float, int], np.ndarray] = {}  # [2, F, 22, 3] joint positions
    decoded: dict[tuple[str, float, int], np.ndarray] = {}  # the same, before the clean-up
    reports: list[dict] = []
    jobs = [(i, g, 0) for i in range(len(songs)) for g in settings.guidances]
    jobs += [(i, headline, seed) for i in range(len(songs)) for seed in range(1, settings.seeds)]
    for index, (song_index, guidance, seed) in enumerate(jobs, 1):
        t0 = time.perf_counter()
        song = songs[song_index]
        noise_seed = noise_seed_of(song_index, settings.noise_offset + seed)
        generated[(song.name, guidance, seed)] = generate(model, song, noise_seed, guidance, settings.steps)
        if cleanup is not None:
            result = cleanup(generated[(song.name, guidance, seed)], song)
            decoded[(song.name, guidance, seed)], cleaned[(song.name, guidance, seed)] = result.decoded, result.cleaned
            if guidance == headline and seed == 0:
                reports.append(result.report)
        progress(f"[{index}/{len(jobs)}] {song.name} guidance {guidance:g} seed {seed}: "
                 f"{time.perf_counter() - t0:.1f} s")

    def clips_of(selected: list[Song], guidance: float | None, seed: int = 0) -> list[Clip]:
        out = []
        for s in selected:
            if guidance is not None and cleanup is not None:
                out += cut_couple(s.name, cleaned[(s.name, guidance, seed)], s.beats_s)
                continue
            motion = s.real_motion if guidance is None else generated[(s.name, guidance, seed)]
            out += cut_clips(Performance(s.name, motion, s.beats_s, s.source))
        return out

    real_row = score_row(REAL_LABEL, clips_of(real_songs, None), reference)
    # The held-out table scores the model on exactly the real row's songs (FID depends on the
    # sample count, so only this table compares like with like); the others add unseen music.
    groups = {HELD_OUT_TABLE: real_songs}
    unseen = [s for s in songs if s.real_motion is None]
    for source in sorted({s.source for s in unseen}):
        groups[source] = [s for s in unseen if s.source == source]
    if unseen:
        groups[ALL_TABLE] = songs
    tables = {}
    for name, selected in groups.items():
        rows = [real_row]
        for guidance in settings.guidances:
            clips = clips_of(selected, guidance)
            if len(clips) < 2:  # FID and the bootstrap need two clips
                progress(f"{name}: only {len(clips)} clip(s), no table")
                break
            rows.append(score_row(row_label(guidance), clips, reference))
        else:
            tables[name] = rows

    mm = None
    if settings.seeds >= 2:
        per_condition: dict[tuple[str, int], list[Clip]] = {}
        for seed in range(settings.seeds):
            for clip in clips_of(songs, headline, seed):
                per_condition.setdefault((clip.performance, clip.start_frame), []).append(clip)
        mm = clip_multimodality(list(per_condition.values()), reference)

    with_without = []
    seed_to_seed = []
    for s in songs:
        if NO_MUSIC_GUIDANCE in settings.guidances and headline != NO_MUSIC_GUIDANCE:
            with_without.append(mean_joint_distance(generated[(s.name, headline, 0)],
                                                    generated[(s.name, NO_MUSIC_GUIDANCE, 0)]))
        if settings.seeds >= 2:
            seed_to_seed.append(mean_joint_distance(generated[(s.name, headline, 0)],
                                                    generated[(s.name, headline, 1)]))
    conditioning = Conditioning(float(np.mean(with_without)) if with_without else float("nan"),
                                float(np.mean(seed_to_seed)) if seed_to_seed else None)
    nearest = []
    if training_library is not None:
        def distances(clips: list[Clip]) -> np.ndarray:
            return np.array([memorisation.nearest_distance(c.couple, training_library) for c in clips])

        real_distances = distances(clips_of(real_songs, None))
        real_p10 = float(np.percentile(real_distances, 10))
        nearest.append(memorisation.score_nearest(REAL_LABEL, real_distances, real_p10))
        for guidance in dict.fromkeys((headline, NO_MUSIC_GUIDANCE)):
            if guidance in settings.guidances:
                nearest.append(memorisation.score_nearest(row_label(guidance), distances(clips_of(songs, guidance)),
                                                          real_p10))
        progress(f"memorisation check: {len(training_library)} training windows")
    cleanup_change = None
    if cleanup is not None:
        served = [c for s in songs for c in cut_couple(s.name, decoded[(s.name, headline, 0)], s.beats_s)]
        cleanup_change = rhythm_change(served, clips_of(songs, headline))
    return EvaluationResult(model.manifest.get("name", "?"), model.manifest, settings, tables, mm,
                            conditioning, songs, generated, time.perf_counter() - started,
                            cleanup_reports=reports, cleanup_change=cleanup_change, memorisation=nearest)




# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------

# --quick: the whole pipeline in seconds (2 songs, 2 DDIM steps): tests the plumbing, not the model.
QUICK = dict(steps=2, held_out_songs=2, unseen_tempos=(), seeds=2, song_seconds=10.0,
             reference_clips=100)
# Full: the 18 held-out pairs of 20 s or more (72 clips) + 6 unseen songs (24 clips), guidances
# manifest/1/0 and a second seed, at the manifest's DDIM steps (what the server samples): 17 min at
# 30 steps, 1 thread, beside a training run (benchmarks/evaluation.md). Fewer clips are too few: at 6 pairs and 6 songs
# of 10 s (12 + 12 clips) two noise draws of one model differed by more than the criteria's margins (FID_k 59 vs 79, tempo
# 0.46 vs 0.58, hand contact 11.5% vs 16.8%; benchmarks/inference.md, "How much one draw moves the numbers").
FULL = dict(steps=None, held_out_songs=18, unseen_tempos=UNSEEN_TEMPOS_BPM, seeds=2,
            song_seconds=20.0, reference_clips=400)


def _git_commit(repo) -> str:
    import subprocess

    def git(*args: str) -> str:
        done = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
        return done.stdout.strip() if done.returncode == 0 else ""

    commit = git("rev-parse", "--short=12", "HEAD") or "unknown"
    return commit + (" + uncommitted changes" if git("status", "--porcelain") else "")


def _machine() -> str:
    import os
    import platform

    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return f"{os.cpu_count()}-core {platform.machine()} ({platform.node()}), load average {load} at the end"


def main(argv: list[str] | None = None) -> int:
    import argparse
    import json
    import sys
    import tempfile
    from pathlib import Path

    from .dataset import DEFAULT_OUT, DatasetError, load_dataset

    repo = Path(__file__).resolve().parents[3]
    parser = argparse.ArgumentParser(prog="python -m duodance_train.evaluate",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("model", nargs="?", type=Path, help="model directory (manifest.json and its two graphs)")
    parser.add_argument("--quick", action="store_true", help="2 songs, 2 DDIM steps: seconds, for tests")
    parser.add_argument("--detectors", action="store_true",
                        help="no model: the rhythm detectors on the raw CMU takes (the ceiling), as JSON")
    parser.add_argument("--dataset", type=Path, default=DEFAULT_OUT / "duodance-salsa-v1.npz")
    parser.add_argument("--steps", type=int,
                        help="DDIM steps (default: the manifest's; --quick 2)")
    parser.add_argument("--guidance", type=float, action="append",
                        help="guidance weights, repeatable; default: the manifest's, 1 and 0 (no music)")
    parser.add_argument("--seeds", type=int, help="noises per song at the headline guidance (≥ 2 for multimodality)")
    parser.add_argument("--noise-offset", type=int, default=0,
                        help="first noise seed per song (model selection on other noises than the report's)")
    parser.add_argument("--out", type=Path, default=repo / "EVALUATION.md")
    parser.add_argument("--plots", type=Path, default=repo / "docs" / "eval")
    parser.add_argument("--threads", type=int, default=2, help="onnxruntime intra-op threads")
    parser.add_argument("--binary", type=Path, default=None,
                        help="the duodance binary for the unseen music's features and --cleanup "
                             "(default: target/release/duodance)")
    parser.add_argument("--cleanup", action="store_true",
                        help="score the model rows after the service's contact clean-up (`duodance cleanup` on every "
                             "generated dance, with the model's skeleton.json); the report adds its measures")
    args = parser.parse_args(argv)

    if args.detectors:
        report = {"raw CMU takes vs their own beat grids": detector_ceiling(*cmu_take_clips())}
        if args.dataset.exists():
            dataset = load_dataset(args.dataset)
            clips = real_test_clips(dataset)
            reference = ClipFeatures.of(training_clips(dataset, FULL["reference_clips"]))
            row = asdict(score_row(REAL_LABEL, clips, reference))
            row.pop("clip_tempi")
            row.pop("fid_g_leading")
            report[f"{args.dataset.name} test pairs vs their dance beats"] = row
        print(json.dumps(report, indent=1, default=float))
        return 0
    if args.model is None:
        parser.error("a model directory is required (or --detectors)")
    plan = dict(QUICK if args.quick else FULL)
    try:
        model = ModelDir.open(args.model, threads=args.threads)
        dataset = load_dataset(args.dataset)
    except (OSError, KeyError, ValueError, DatasetError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    manifest_guidance = float(model.manifest["sampler"]["guidance"])
    default_guidances = (manifest_guidance, NO_MUSIC_GUIDANCE) if args.quick else (manifest_guidance, 1.0, NO_MUSIC_GUIDANCE)
    guidances = tuple(dict.fromkeys(args.guidance or default_guidances))
    # --quick's two steps (never more than the model's own default), else the model's default.
    model_steps = int(model.manifest["sampler"]["steps"])
    steps = args.steps or (min(plan["steps"], model_steps) if plan["steps"] else model_steps)
    settings = Settings(steps=steps, guidances=guidances,
                        seeds=args.seeds or plan["seeds"], song_seconds=plan["song_seconds"],
                        noise_offset=args.noise_offset)
    feature_set = model.manifest["features"]["set"]
    try:
        songs = held_out_songs(dataset, feature_set, plan["held_out_songs"], plan["song_seconds"])
        with tempfile.TemporaryDirectory() as workdir:
            songs += unseen_synthetic_songs(feature_set, plan["song_seconds"] + 1.0, workdir,
                                            plan["unseen_tempos"], args.binary)
        reference = training_clips(dataset, plan["reference_clips"])
        library = memorisation.clip_library(
            (couple_positions(p.motion) for p in dataset.split("train") if len(p.motion) >= CLIP_FRAMES),
            CLIP_FRAMES)
        with tempfile.TemporaryDirectory() as cleanup_dir:
            from . import audio_cli

            binary = args.binary or audio_cli.DEFAULT_BINARY
            cleanup = (lambda motion, song: audio_cli.cleanup(motion, args.model / "skeleton.json", Path(cleanup_dir),
                                                              binary, song.music_beats_s)
                       ) if args.cleanup else None
            result = run_evaluation(model, songs, reference, settings,
                                    progress=lambda line: print(line, file=sys.stderr, flush=True), cleanup=cleanup,
                                    training_library=library)
    except (EvaluationError, ValueError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    from .evaluation_report import write_report

    command = "python -m duodance_train.evaluate " + " ".join(argv if argv is not None else sys.argv[1:])
    write_report(result, args.out, args.plots, command, _git_commit(repo), _machine())
    print(f"wrote {args.out} ({result.seconds / 60:.1f} min)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

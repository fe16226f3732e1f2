"""Scoring for the evaluation: performances cut into 5-second clips, and clips turned into numbers.

A :class:`Performance` (a couple's motion and the beats it should step on) is cut into
:class:`Clip` objects; :func:`score_row` scores a set of clips against the reference (training) clips'
:class:`ClipFeatures` with the same code for every row of the report (:mod:`metrics`,
:mod:`motion_tempo`) and gives a :class:`RowScores`. Across rows: :func:`mean_joint_distance` (the
conditioning test) and :func:`clip_multimodality`; on real clips alone: :func:`detector_ceiling`.

Nothing here needs a model: the tests exercise it on synthetic and real motion.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from . import metrics
from . import motion_tempo as tempo
from .constants import DIMS_PER_DANCER, FPS, PAIR_DIMS, WINDOW_FRAMES
from .representation import canonicalize, positions_of

CLIP_FRAMES = WINDOW_FRAMES  # 5 s: the judged unit of tempo following (one sampler window)
BOOTSTRAP_RESAMPLES = 2000


class EvaluationError(ValueError):
    """Inputs the evaluation cannot score (too short, no beats, missing model files…)."""


@dataclass(frozen=True)
class Performance:
    """A couple dancing to one piece of music.

    motion: [T, 524] world motion (lead | follow, metres, 30 fps);
    beats_s: the beats the couple should step on, seconds from the motion's frame 0: the music's
    beats, with midpoints added or every second one dropped where the data pipeline dances that
    tempo at double or half time (:func:`evaluation_songs.dance_beats_for`, the dataset's
    ``dance_beats_s``);
    source: which music set it belongs to (e.g. "held-out takes' music (synthetic)")."""

    name: str
    motion: np.ndarray
    beats_s: np.ndarray
    source: str


@dataclass(frozen=True)
class Clip:
    """5 s of a performance. couple: [2, 150, 22, 3]; beat_frames: its dance beats in clip frames."""

    performance: str
    start_frame: int
    couple: np.ndarray
    beat_frames: np.ndarray

    @property
    def music_bpm(self) -> float:
        """The dance tempo of this clip (bpm) from its median beat interval (drifting tracks too)."""
        return 60.0 * FPS / float(np.median(np.diff(self.beat_frames)))


def couple_positions(motion: np.ndarray) -> np.ndarray:
    """[T, 524] → [2, T, 22, 3] (lead, follow) joint positions."""
    motion = np.asarray(motion)
    if motion.ndim != 2 or motion.shape[1] != PAIR_DIMS:
        raise EvaluationError(f"motion must be [T, {PAIR_DIMS}], got {motion.shape}")
    return np.stack([positions_of(motion[:, :DIMS_PER_DANCER]),
                     positions_of(motion[:, DIMS_PER_DANCER:])]).astype(np.float64)


def cut_clips(performance: Performance, clip_frames: int = CLIP_FRAMES) -> list[Clip]:
    """Non-overlapping clips of ``clip_frames``; a clip with fewer than 3 beats (a pause in the
    music) is skipped, since its tempo and beat phases are undefined."""
    return cut_couple(performance.name, couple_positions(performance.motion), performance.beats_s, clip_frames)


def cut_couple(name: str, couple: np.ndarray, beats_s: np.ndarray, clip_frames: int = CLIP_FRAMES) -> list[Clip]:
    """:func:`cut_clips` of joint positions ``couple`` [2, T, 22, 3] and their music's beats (s)."""
    beat_frames = np.asarray(beats_s, dtype=np.float64) * FPS
    clips = []
    for start in range(0, couple.shape[1] - clip_frames + 1, clip_frames):
        inside = beat_frames[(beat_frames >= start) & (beat_frames < start + clip_frames)] - start
        if inside.size >= 3:
            clips.append(Clip(name, start, couple[:, start:start + clip_frames], inside))
    return clips


# ---------------------------------------------------------------------------------------------
# Feature sets of clips
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ClipFeatures:
    """Per-dancer Bailando features (both dancers pooled as samples) and per-couple duet features.

    kinetic: [2N, 66]; geometric: [2N, 32]; duet: [N, 100]."""

    kinetic: np.ndarray
    geometric: np.ndarray
    duet: np.ndarray

    @staticmethod
    def of(clips: list[Clip]) -> "ClipFeatures":
        if len(clips) < 2:
            raise EvaluationError(f"a feature set needs at least 2 clips, got {len(clips)}")
        dancers = [dancer for clip in clips for dancer in clip.couple]
        return ClipFeatures(
            kinetic=np.stack([metrics.kinetic_features(d) for d in dancers]),
            geometric=np.stack([metrics.geometric_features(d) for d in dancers]),
            duet=np.stack([metrics.duet_features(clip.couple) for clip in clips]),
        )


# ---------------------------------------------------------------------------------------------
# One row of the report
# ---------------------------------------------------------------------------------------------

@dataclass
class RowScores:
    """Every per-row number of EVALUATION.md (units in the report's legend)."""

    label: str
    clips: int
    fid_k: float
    fid_g: float
    div_k: float
    div_g: float
    fid_cd: float
    div_cd: float
    bas: float
    bed: float
    pfc: float
    acceleration: float  # m/s²
    penetration_pct: float
    hand_contact_pct: float
    foot_skating_pct: float
    tempo_fraction: float
    tempo_fraction_shuffled: float
    tempo_gap: tempo.Interval
    plv: float
    plv_shuffled: float
    plv_gap: tempo.Interval
    # Per clip: (performance, dance bpm of the music, detected step bpm), for the tempo plot/table.
    clip_tempi: list[tuple[str, float, float]] = field(default_factory=list, repr=False)
    # The geometric features that make FID_g: (feature, share of the diagonal terms, fraction of
    # frames holding it in the reference, in this row), the LEADING_FID_G_FEATURES largest.
    fid_g_leading: list[tuple[str, float, float, float]] = field(default_factory=list, repr=False)

    def as_dict(self) -> dict:
        return asdict(self)


LEADING_FID_G_FEATURES = 3


def score_row(label: str, clips: list[Clip], reference: ClipFeatures,
              shuffle_seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES) -> RowScores:
    """Scores a set of clips against the reference (training) features."""
    features = ClipFeatures.of(clips)
    kinetic = metrics.distribution_scores(reference.kinetic, features.kinetic)
    geometric = metrics.distribution_scores(reference.geometric, features.geometric)
    duet = metrics.distribution_scores(reference.duet, features.duet)

    matched = [tempo.clip_rhythm(c.couple, c.beat_frames, c.music_bpm) for c in clips]
    order = tempo.derangement(len(clips), seed=shuffle_seed)
    shuffled = [tempo.clip_rhythm(c.couple, clips[j].beat_frames, clips[j].music_bpm)
                for c, j in zip(clips, order)]

    def per_dancer_mean(function) -> float:
        return float(np.mean([function(dancer) for clip in clips for dancer in clip.couple]))

    fid_g_leading = [(metrics.GEOMETRIC_FEATURE_NAMES[dim], share, float(reference.geometric[:, dim].mean()),
                      float(features.geometric[:, dim].mean()))
                     for dim, share in metrics.frechet_diagonal_shares(reference.geometric, features.geometric)
                     [:LEADING_FID_G_FEATURES]]
    bas = float(np.mean([metrics.beat_align_score(clip.beat_frames,
                                                  metrics.kinematic_velocity_minima(dancer))
                         for clip in clips for dancer in clip.couple]))
    return RowScores(
        label=label,
        clips=len(clips),
        fid_k=kinetic.fid, fid_g=geometric.fid, div_k=kinetic.diversity, div_g=geometric.diversity,
        fid_cd=duet.fid, div_cd=duet.diversity,
        bas=bas,
        bed=float(np.mean([metrics.beat_echo_degree(c.couple) for c in clips])),
        pfc=per_dancer_mean(metrics.physical_foot_contact),
        acceleration=float(np.mean([metrics.mean_joint_acceleration(c.couple) for c in clips])),
        penetration_pct=float(np.mean([metrics.cross_penetration_percent(c.couple) for c in clips])),
        hand_contact_pct=float(np.mean([metrics.hand_contact_percent(c.couple) for c in clips])),
        foot_skating_pct=per_dancer_mean(metrics.foot_skating_percent),
        tempo_fraction=tempo.tempo_fraction(matched),
        tempo_fraction_shuffled=tempo.tempo_fraction(shuffled),
        tempo_gap=tempo.paired_bootstrap_difference(matched, shuffled, tempo.tempo_fraction,
                                                    resamples, seed=shuffle_seed),
        plv=tempo.pooled_plv(matched),
        plv_shuffled=tempo.pooled_plv(shuffled),
        plv_gap=tempo.paired_bootstrap_difference(matched, shuffled, tempo.pooled_plv,
                                                  resamples, seed=shuffle_seed),
        clip_tempi=[(c.performance, r.music_bpm, r.motion_bpm) for c, r in zip(clips, matched)],
        fid_g_leading=fid_g_leading,
    )


# ---------------------------------------------------------------------------------------------
# Scores across rows: does the audio steer the motion, how varied are samples
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RhythmChange:
    """What a change of the motion (the contact clean-up) does to the judged rhythm and smoothness
    of the same clips: each measure before and after, and after − before with the paired bootstrap
    95% interval over clips (the matched-vs-shuffled test's, :func:`motion_tempo.paired_bootstrap_difference`).

    tempo: fraction of clips whose step tempo follows the music; plv: pooled phase locking of foot
    landings; acceleration: mean over clips of the mean joint acceleration, m/s²."""

    clips: int
    tempo: tuple[float, float, tempo.Interval]
    plv: tuple[float, float, tempo.Interval]
    acceleration: tuple[float, float, tempo.Interval]


def rhythm_change(before: list[Clip], after: list[Clip], resamples: int = BOOTSTRAP_RESAMPLES) -> RhythmChange:
    """:class:`RhythmChange` of clips ``before`` → ``after``: the same clips (names, start frames
    and beats equal, one list per version of the motion)."""
    if [(c.performance, c.start_frame) for c in before] != [(c.performance, c.start_frame) for c in after]:
        raise EvaluationError("the clips before and after a change must be the same clips")
    rhythm = [[tempo.clip_rhythm(c.couple, c.beat_frames, c.music_bpm) for c in clips] for clips in (before, after)]
    acceleration = [[metrics.mean_joint_acceleration(c.couple) for c in clips] for clips in (before, after)]

    def measure(statistic, values):
        interval = tempo.paired_bootstrap_difference(values[1], values[0], statistic, resamples=resamples)
        return statistic(values[0]), statistic(values[1]), interval

    return RhythmChange(
        clips=len(before),
        tempo=measure(tempo.tempo_fraction, rhythm),
        plv=measure(tempo.pooled_plv, rhythm),
        acceleration=measure(lambda values: float(np.mean(values)), acceleration),
    )


def mean_joint_distance(motion_a: np.ndarray, motion_b: np.ndarray) -> float:
    """Mean per-joint distance (metres) between two pair motions [T, 524] after putting each in
    its canonical frame (docs/contracts.md §3: the lead's pelvis at the origin facing +Z at frame 0),
    over frames, joints and both dancers — the thesis' conditioning test."""
    if motion_a.shape != motion_b.shape:
        raise EvaluationError(f"motions differ in shape: {motion_a.shape} vs {motion_b.shape}")
    a = couple_positions(canonicalize(np.asarray(motion_a, np.float64)))
    b = couple_positions(canonicalize(np.asarray(motion_b, np.float64)))
    return float(np.linalg.norm(a - b, axis=-1).mean())


def clip_multimodality(samples_per_condition: list[list[Clip]], reference: ClipFeatures
                       ) -> tuple[float, float]:
    """(MM_k, MM_g): mean distance between clips generated for the same music from different
    noise, on reference-normalised kinetic / geometric features (both dancers concatenated)."""
    if not samples_per_condition or min(len(s) for s in samples_per_condition) < 2:
        raise EvaluationError("multimodality needs ≥ 2 samples for every condition")
    results = []
    for extract, ref in ((metrics.kinetic_features, reference.kinetic),
                         (metrics.geometric_features, reference.geometric)):
        raw = np.stack([np.stack([np.stack([extract(d) for d in clip.couple]) for clip in samples])
                        for samples in samples_per_condition])  # [C, S, 2, D]
        conditions, samples, dancers, dims = raw.shape
        normalised = metrics.normalize_by_reference(ref, raw.reshape(-1, dims))[1]
        results.append(metrics.multimodality(normalised.reshape(conditions, samples, -1)))
    return results[0], results[1]


# ---------------------------------------------------------------------------------------------
# The detectors' ceiling: real clips alone
# ---------------------------------------------------------------------------------------------

def detector_ceiling(clips: list[Clip], take_bpm: dict[str, float], seed: int = 0) -> dict:
    """The rhythm detectors on real clips: tempo fraction against each clip's local beat-grid
    tempo and against its take's tempo (a constant-tempo song, as the warped dataset pairs are),
    PLV against its own and shuffled beats, and the data pipeline's whole-take period estimator
    run per clip for comparison."""
    from . import kinematic_beats

    matched = [tempo.clip_rhythm(c.couple, c.beat_frames, c.music_bpm) for c in clips]
    order = tempo.derangement(len(clips), seed=seed)
    shuffled = [tempo.clip_rhythm(c.couple, clips[j].beat_frames, clips[j].music_bpm)
                for c, j in zip(clips, order)]
    take_estimator = {}
    for low, high in ((100.0, 200.0), (120.0, 240.0)):
        hits = [tempo.tempo_matches(60.0 * FPS / kinematic_beats.estimate_period(
            tempo.step_speed(c.couple), (low, high)), take_bpm[c.performance]) for c in clips]
        take_estimator[f"kinematic_beats.estimate_period {low:g}-{high:g} bpm"] = float(np.mean(hits))
    take_estimator["motion_tempo.dominant_step_tempo 80-240 bpm"] = float(np.mean(
        [tempo.tempo_matches(r.motion_bpm, take_bpm[c.performance]) for r, c in zip(matched, clips)]))
    return {
        "clips": len(clips),
        "tempo_fraction_vs_clip_grid_tempo": tempo.tempo_fraction(matched),
        "tempo_fraction_shuffled": tempo.tempo_fraction(shuffled),
        "tempo_fraction_vs_take_tempo_by_estimator": take_estimator,
        "plv": tempo.pooled_plv(matched),
        "plv_shuffled": tempo.pooled_plv(shuffled),
        "plv_gap": asdict(tempo.paired_bootstrap_difference(matched, shuffled, tempo.pooled_plv,
                                                            seed=seed)),
        "acceleration_m_s2": float(np.mean([metrics.mean_joint_acceleration(c.couple) for c in clips])),
        "hand_contact_pct": float(np.mean([metrics.hand_contact_percent(c.couple) for c in clips])),
        "penetration_pct": float(np.mean([metrics.cross_penetration_percent(c.couple) for c in clips])),
        "foot_skating_pct": float(np.mean([metrics.foot_skating_percent(d)
                                           for c in clips for d in c.couple])),
    }


"""Pitch-preserving time stretching of real recordings (librosa's phase vocoder).

The dataset stretches its training tracks to music tempi they leave empty, and the tempo sweep
(:mod:`tempo_sweep`) stretches held-out recordings across 60–200 bpm. Both know the time map
they applied, so the stretched beats are the original's tracked beats mapped through it: the
tracker, run anew on stretched audio, picks another octave or lag for about a third of the pieces.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# Peak level of a written file: the vocoder's output can exceed the input's peak.
PEAK = 0.98
# Crossfade between the segments of a tempo ramp, seconds: no click at each speed change.
RAMP_CROSSFADE_S = 0.02


def _mono(path: Path, seconds: float | None) -> tuple[np.ndarray, int]:
    import soundfile

    samples, rate = soundfile.read(path, dtype="float32", always_2d=True,
                                   frames=-1 if seconds is None else int(seconds * soundfile.info(path).samplerate))
    return samples.mean(axis=1), rate


def _write(path: Path, samples: np.ndarray, rate: int) -> None:
    import soundfile

    samples = samples * min(1.0, PEAK / max(float(np.abs(samples).max()), 1e-9))
    soundfile.write(path, samples, rate, subtype="PCM_16")


def stretch_file(source: Path, speed: float, out: Path, source_seconds: float | None = None) -> float:
    """``source`` (its first ``source_seconds``, default all) played ``speed`` times as fast with
    its pitch kept, written to ``out`` as 16-bit mono WAV at the source's rate. Returns the
    written duration, seconds. Beat at source time t → t / speed."""
    import librosa

    samples, rate = _mono(source, source_seconds)
    stretched = librosa.effects.time_stretch(samples, rate=speed)
    _write(out, stretched, rate)
    return len(stretched) / rate


def ramp_file(source: Path, speeds: np.ndarray, segment_s: float, out: Path) -> np.ndarray:
    """``source`` cut into consecutive ``segment_s``-second pieces (source time), piece k played
    ``speeds[k]`` times as fast, joined with short crossfades: a song whose tempo changes.
    Returns the time map as [K + 1, 2] (source time, output time) knots, piecewise linear between
    them (a beat's output time is ``np.interp(t, knots[:, 0], knots[:, 1])``)."""
    import librosa

    samples, rate = _mono(source, segment_s * len(speeds))
    fade = int(RAMP_CROSSFADE_S * rate)
    out_samples = np.zeros(0, dtype=np.float32)
    knots = [(0.0, 0.0)]
    for k, speed in enumerate(speeds):
        piece = samples[int(k * segment_s * rate):int((k + 1) * segment_s * rate)]
        if len(piece) < rate // 10:
            break
        stretched = librosa.effects.time_stretch(piece, rate=float(speed))
        if len(out_samples) >= fade and len(stretched) >= fade:
            ramp = np.linspace(0.0, 1.0, fade, dtype=np.float32)
            stretched[:fade] = stretched[:fade] * ramp + out_samples[-fade:] * (1 - ramp)
            out_samples = out_samples[:-fade]
        out_samples = np.concatenate([out_samples, stretched])
        knots.append((knots[-1][0] + len(piece) / rate, len(out_samples) / rate))
    _write(out, out_samples, rate)
    return np.asarray(knots)

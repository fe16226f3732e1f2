"""Procedural latin-style music whose beats are known exactly (the synthetic half of the pairing).

A piece is a loop of 8-count phrases (two 4/4 bars, the salsa 8-count; count 1 = bar 1 beat 1) at a
constant tempo, rendered at :data:`SAMPLE_RATE` (15,360 Hz, the feature front-end's rate, so no
resampling stands between these samples and the features). Instruments, each one optional and with
random level, pitch and decay drawn from the seed:

- clave, son clave 3-2 or 2-3 (bar of three: 1, 1a… i.e. eighths 0, 3, 6; bar of two: eighths 2, 4);
- conga tumbao: heel/toe on 1 and 3, slap on 2, two open tones on 4 and 4-and;
- bongo bell (cowbell) on every beat, accented on 1 and 3, and a low tumba drum on every beat: the
  beat must be audible through the off-beat montuno and bass, or beat trackers lock half a beat off;
- anticipated bass (tumbao): notes on 2-and and 4 of each bar, root then fifth of the chord;
- piano montuno: chord stabs on the off-beat eighths, two-bar I–IV–V–IV progression;
- shaker: filtered noise on every eighth, accented off-beats.

Beat ``k`` (0-based) sits at ``first_beat_s + k · 60 / tempo_bpm`` and has count
``(first_count − 1 + k) mod 8 + 1``. Onsets are placed on the exact sample ``round(t · rate)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .constants import SAMPLE_RATE

BEATS_PER_PHRASE = 8
EIGHTHS_PER_PHRASE = 16
CLAVE_32 = [0, 3, 6, 10, 12]  # eighth-note positions in the 2-bar phrase (3 side first)
CLAVE_23 = [2, 4, 8, 11, 14]
MONTUNO_EIGHTHS = [1, 3, 4, 6, 9, 11, 12, 14]  # syncopated stabs
PROGRESSION = [0, 5, 7, 5]  # semitones above the key: I IV V IV, one chord per bar


class SynthError(ValueError):
    """Parameters outside what the synthesiser renders (non-positive tempo or duration)."""


@dataclass
class SynthPiece:
    """A rendered piece: mono float32 samples and its exact beat grid."""

    samples: np.ndarray  # [N] float32 in [-1, 1], SAMPLE_RATE
    tempo_bpm: float
    beats_s: np.ndarray  # [B] exact beat times
    counts: np.ndarray  # [B] 1…8
    instruments: dict[str, float] = field(default_factory=dict)  # name → level (0 = absent)

    @property
    def duration_s(self) -> float:
        return len(self.samples) / SAMPLE_RATE


def _decay_tone(freqs: list[float], amps: list[float], decay_s: float, length_s: float) -> np.ndarray:
    t = np.arange(int(length_s * SAMPLE_RATE)) / SAMPLE_RATE
    tone = sum(a * np.sin(2 * np.pi * f * t) for f, a in zip(freqs, amps))
    attack = np.minimum(1.0, t / 0.002)  # 2 ms attack: no click
    return (tone * attack * np.exp(-t / decay_s)).astype(np.float64)


def _noise_burst(rng: np.random.Generator, decay_s: float, length_s: float, smooth: int) -> np.ndarray:
    n = int(length_s * SAMPLE_RATE)
    noise = rng.standard_normal(n)
    if smooth > 1:
        noise = np.convolve(noise, np.ones(smooth) / smooth, mode="same")
    noise -= np.convolve(noise, np.ones(9) / 9, mode="same") * 0.5  # tilt towards the highs
    return noise * np.exp(-np.arange(n) / SAMPLE_RATE / decay_s)


def _add(track: np.ndarray, onset_s: float, sound: np.ndarray, gain: float) -> None:
    start = int(round(onset_s * SAMPLE_RATE))
    if start >= len(track) or start < 0:
        return
    stop = min(len(track), start + len(sound))
    track[start:stop] += gain * sound[: stop - start]


def synthesize(
    tempo_bpm: float, duration_s: float, seed: int, first_beat_s: float = 0.0, first_count: int = 1
) -> SynthPiece:
    """Render a piece; the seed picks instruments, timbres, levels, key and clave direction."""
    if not (40.0 <= tempo_bpm <= 300.0) or duration_s <= 0 or first_beat_s < 0 or not 1 <= first_count <= 8:
        raise SynthError(f"tempo {tempo_bpm} bpm, duration {duration_s} s, first beat {first_beat_s} s, "
                         f"count {first_count}: out of range")
    rng = np.random.default_rng(seed)
    beat_s = 60.0 / tempo_bpm
    eighth_s = beat_s / 2
    n = int(round(duration_s * SAMPLE_RATE))
    track = np.zeros(n)
    # The phrase containing the first beat starts (first_count − 1) beats earlier.
    phrase_start = first_beat_s - (first_count - 1) * beat_s
    phrases = int(np.ceil((duration_s - phrase_start) / (BEATS_PER_PHRASE * beat_s))) + 1

    levels = {name: (rng.uniform(0.3, 1.0) if rng.random() < p else 0.0)
              for name, p in [("clave", 0.9), ("conga", 0.9), ("cowbell", 1.0), ("tumba", 1.0), ("bass", 0.85),
                              ("piano", 0.8), ("shaker", 0.6)]}
    if not any(levels.values()):
        levels["clave"] = 1.0
    clave = CLAVE_32 if rng.random() < 0.5 else CLAVE_23
    key_hz = 110.0 * 2 ** (rng.integers(0, 12) / 12)  # A2 … G#3
    pitch = {name: 2 ** rng.uniform(-0.25, 0.25) for name in levels}
    decay = {name: rng.uniform(0.7, 1.4) for name in levels}

    clave_hit = _decay_tone([2300 * pitch["clave"], 3500 * pitch["clave"]], [1.0, 0.3], 0.025 * decay["clave"], 0.15)
    conga_open = _decay_tone([330 * pitch["conga"], 660 * pitch["conga"]], [1.0, 0.2], 0.12 * decay["conga"], 0.5)
    conga_low = _decay_tone([220 * pitch["conga"]], [1.0], 0.06 * decay["conga"], 0.3)
    conga_slap = _decay_tone([420 * pitch["conga"]], [0.6], 0.03, 0.15) + _noise_burst(rng, 0.02, 0.15, 2) * 0.5
    bell = _decay_tone([560 * pitch["cowbell"], 845 * pitch["cowbell"]], [1.0, 0.7], 0.08 * decay["cowbell"], 0.3)
    shake = _noise_burst(rng, 0.03 * decay["shaker"], 0.1, 1) * 0.4
    tumba = _decay_tone([75 * pitch["tumba"], 150 * pitch["tumba"]], [1.0, 0.3], 0.09 * decay["tumba"], 0.4)

    rendered: dict[tuple[str, float], np.ndarray] = {}  # a progression repeats: render each note once

    def bass_note(hz: float) -> np.ndarray:
        if ("bass", hz) not in rendered:
            rendered["bass", hz] = _decay_tone([hz, 2 * hz, 3 * hz], [1.0, 0.35, 0.1], 0.35 * decay["bass"], 2 * beat_s)
        return rendered["bass", hz]

    def piano_chord(root_hz: float) -> np.ndarray:
        if ("piano", root_hz) not in rendered:
            notes = [root_hz, root_hz * 2 ** (4 / 12), root_hz * 2 ** (7 / 12), root_hz * 2]
            rendered["piano", root_hz] = sum(
                _decay_tone([f, 2 * f, 3 * f], [1.0, 0.4, 0.15], 0.18 * decay["piano"], 0.6) for f in notes) / 4
        return rendered["piano", root_hz]

    for p in range(phrases):
        t0 = phrase_start + p * BEATS_PER_PHRASE * beat_s
        for e in clave:
            _add(track, t0 + e * eighth_s, clave_hit, 0.5 * levels["clave"])
        for beat in range(BEATS_PER_PHRASE):
            tb = t0 + beat * beat_s
            in_bar = beat % 4
            _add(track, tb, bell, (0.6 if in_bar in (0, 2) else 0.45) * levels["cowbell"])
            _add(track, tb, tumba, 0.8 * levels["tumba"])
            if in_bar in (0, 2):
                _add(track, tb, conga_low, 0.4 * levels["conga"])
            elif in_bar == 1:
                _add(track, tb, conga_slap, 0.5 * levels["conga"])
            else:
                _add(track, tb, conga_open, 0.6 * levels["conga"])
                _add(track, tb + eighth_s, conga_open, 0.6 * levels["conga"])
        for bar in range(2):
            chord_hz = key_hz * 2 ** (PROGRESSION[(2 * p + bar) % 4] / 12)
            tbar = t0 + bar * 4 * beat_s
            _add(track, tbar + 1.5 * beat_s, bass_note(chord_hz / 2), 0.6 * levels["bass"])
            _add(track, tbar + 3.0 * beat_s, bass_note(chord_hz / 2 * 1.5), 0.6 * levels["bass"])
        for e in MONTUNO_EIGHTHS:
            chord_hz = key_hz * 2 * 2 ** (PROGRESSION[(2 * p + e // 8) % 4] / 12)
            _add(track, t0 + e * eighth_s, piano_chord(chord_hz), 0.25 * levels["piano"])
        for e in range(EIGHTHS_PER_PHRASE):
            _add(track, t0 + e * eighth_s, shake, (0.15 if e % 2 else 0.3) * levels["shaker"])

    peak = np.abs(track).max()
    samples = (track / peak * rng.uniform(0.5, 0.9)).astype(np.float32) if peak > 0 else track.astype(np.float32)
    count = int(np.floor((duration_s - first_beat_s) / beat_s)) + 1
    beats = first_beat_s + np.arange(count) * beat_s
    beats = beats[beats < duration_s]
    counts = (first_count - 1 + np.arange(len(beats))) % BEATS_PER_PHRASE + 1
    return SynthPiece(samples, float(tempo_bpm), beats, counts, {k: round(v, 3) for k, v in levels.items()})


def write_wav(path, samples: np.ndarray) -> None:
    """16-bit PCM mono WAV at SAMPLE_RATE (what `duodance features` will decode)."""
    import soundfile

    soundfile.write(str(path), samples, SAMPLE_RATE, subtype="PCM_16")

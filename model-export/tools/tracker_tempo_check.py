"""How often `duodance beats` hears the tempo a dance must follow, on music whose tempo is known.

Two sets, both with a known tempo:
- the dataset's synthetic pieces (`synth_music`, exact tempo; their WAVs under data/build/audio,
  so build the dataset first), 174 pieces at 65–215 bpm;
- the tempo sweep's stretches (`tempo_sweep.stretched_sources`: its sources stretched to two tempi
  in each 10-bpm band from 60 to 199, pitch kept), whose tempo is the target.

For each it prints how the tracked tempo relates to the true one (1, 1/2, 2, 2/3, 3/2 or the ratio)
per tempo, and on how many the tracked beats give the dance tempo of the true tempo under
`pairing.dance_tempo` of `pairing.music_tempo`, as the service's beat sync reads them (an octave
error gives the same dance; a 2/3 error does not). Last, on the
sweep's song whose tempo ramps (`tempo_sweep.ramp_song`), how many of its beats the tracker finds
within 70 ms (the beat F-measure's window), and its tempo at the start and the end:

    cd model-export && OMP_NUM_THREADS=2 .venv/bin/python tools/tracker_tempo_check.py [--binary BIN]
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from duodance_train import audio_cli  # noqa: E402
from duodance_train.pairing import PairingError, dance_tempo, music_tempo  # noqa: E402
from duodance_train.tempo_sweep import ramp_song, stretched_sources  # noqa: E402

BUILD = Path(__file__).resolve().parents[1] / "data" / "build"
RATIOS = (("1", 1.0), ("1/2", 0.5), ("2", 2.0), ("2/3", 2 / 3), ("3/2", 1.5))
TOLERANCE = 0.04  # relative, as the dataset card's tracker line
BEAT_WINDOW_S = 0.07


def relation(tracked: float, true: float) -> str:
    for name, ratio in RATIOS:
        if abs(tracked / true / ratio - 1) < TOLERANCE:
            return name
    return f"{tracked / true:.2f}"


def known_tempo_music(binary: Path, workdir: Path) -> list[tuple[str, float, Path]]:
    """(set, true bpm, audio) of every piece with a known tempo."""
    index = json.loads((BUILD / "duodance-salsa-v1.json").read_text())
    music = [("synthetic", float(a["tempo_bpm"]), BUILD / "audio" / a["file"])
             for a in index["audio"].values() if a["source"] == "synthetic"]
    music += [("sweep", target, wav) for _, target, wav, _ in stretched_sources(workdir, binary)]
    return music


def heard_dance_tempo(beats_s: np.ndarray) -> float:
    """The dance tempo the service's beat sync takes from tracked beats; NaN where there is none."""
    try:
        return dance_tempo(music_tempo(beats_s))
    except PairingError:
        return float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--binary", type=Path, default=audio_cli.DEFAULT_BINARY)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        ramp_wav, ramp_beats = ramp_song(Path(tmp), args.binary)
        tracked_ramp = np.asarray(audio_cli.beats(ramp_wav, args.binary)["beats_s"])
        music = known_tempo_music(args.binary, Path(tmp))
        rows: dict[tuple[str, float], collections.Counter] = collections.defaultdict(collections.Counter)
        right: collections.Counter = collections.Counter()
        total: collections.Counter = collections.Counter()
        for name, true, path in music:
            heard = audio_cli.beats(path, args.binary)
            rows[(name, true)][relation(float(heard["tempo_bpm"]), true)] += 1
            total[name] += 1
            right[name] += abs(heard_dance_tempo(np.asarray(heard["beats_s"])) / dance_tempo(true) - 1) < TOLERANCE
    print("| set | bpm | pieces | tracked / true |")
    print("|---|---|---|---|")
    for (name, true), counts in sorted(rows.items()):
        spread = ", ".join(f"{k}: {n}" for k, n in counts.most_common())
        print(f"| {name} | {true:g} | {sum(counts.values())} | {spread} |")
    print()
    for name in total:
        print(f"{name}: the dance tempo of the true tempo on {right[name]} of {total[name]}")
    found = sum(np.min(np.abs(tracked_ramp - beat)) < BEAT_WINDOW_S for beat in ramp_beats)
    intervals = np.diff(tracked_ramp)
    print(f"ramp: {found} of its {len(ramp_beats)} beats tracked within {1000 * BEAT_WINDOW_S:g} ms "
          f"({len(tracked_ramp)} tracked beats, {60 / np.median(intervals[:5]):.0f} bpm at the start, "
          f"{60 / np.median(intervals[-5:]):.0f} at the end)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

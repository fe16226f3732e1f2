"""The Rust binary as the Python side sees it: ``duodance features`` and ``duodance beats`` (the
audio front-end) and ``duodance cleanup`` (the contact clean-up stage).

Training and serving must share one implementation of the features (docs/contracts.md §1), so the
dataset never computes them in Python: it calls the release binary on the exact audio file of each
pair. The base sets are stored separately (``mel+rhythm`` is the concatenation ``mel | rhythm``).
Likewise the evaluation scores cleaned dances by handing the sampler's motion to the service's
own clean-up (:func:`cleanup`), not a Python copy of it.
"""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .constants import FEATURE_DIMS

REPO_ROOT = Path(__file__).resolve().parents[3]
DEFAULT_BINARY = REPO_ROOT / "target" / "release" / "duodance"
BASE_SETS = ("baseline", "mel", "rhythm")
TIMEOUT_S = 300


class AudioCliError(RuntimeError):
    """The binary is missing, not built yet, failed on a file, or wrote something unexpected."""


def _run(binary: Path, args: list[str]) -> str:
    if not Path(binary).exists():
        raise AudioCliError(f"{binary} not found: build it with `cargo build --release -p duodance`")
    try:
        done = subprocess.run([str(binary), *args], capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        raise AudioCliError(f"`duodance {' '.join(args)}` took more than {TIMEOUT_S} s") from exc
    if done.returncode != 0:
        raise AudioCliError(f"`duodance {' '.join(args)}` failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    return done.stdout


def features(audio: Path, feature_set: str, out: Path, binary: Path = DEFAULT_BINARY) -> np.ndarray:
    """``duodance features AUDIO --set SET --out OUT.npy``; returns the ``[frames, dims]`` float32 array."""
    _run(binary, ["features", str(audio), "--set", feature_set, "--out", str(out)])
    array = np.load(out)
    dims = sum(FEATURE_DIMS[name] for name in feature_set.split("+"))
    if array.dtype != np.float32 or array.ndim != 2 or array.shape[1] != dims:
        raise AudioCliError(f"{out}: expected float32 [frames, {dims}], got {array.dtype} {array.shape}")
    return array


def beats(audio: Path, binary: Path = DEFAULT_BINARY) -> dict:
    """``duodance beats AUDIO`` → ``{"tempo_bpm", "beats_s", "duration_s", "warnings"}``."""
    text = _run(binary, ["beats", str(audio)])
    try:
        result = json.loads(text)
        result["beats_s"] = [float(b) for b in result["beats_s"]]
        result["tempo_bpm"] = float(result["tempo_bpm"])
        result["duration_s"] = float(result["duration_s"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise AudioCliError(f"`duodance beats {audio}` printed unexpected JSON: {text[:200]!r}") from exc
    return result


@dataclass(frozen=True)
class CleanupResult:
    """``duodance cleanup`` of the sampler's motion: the dance as the service decodes it and the
    same dance cleaned (joint positions [2, T, 22, 3], lead and follow, metres), and the command's
    report (contact measures raw and cleaned)."""

    decoded: np.ndarray
    cleaned: np.ndarray
    report: dict


def cleanup(motion: np.ndarray, skeleton: Path, workdir: Path, binary: Path = DEFAULT_BINARY,
            music_beats_s: np.ndarray | None = None) -> CleanupResult:
    """``duodance cleanup`` on the sampler's motion [T, 524], decoded with the model's
    ``skeleton.json`` as the service decodes it; with ``music_beats_s`` (the beat tracker's beats
    of the song, seconds, as :func:`beats` reads them) its beat sync runs first, as the service's
    does. ``decoded`` is the dance before both."""
    raw = Path(workdir) / "raw-motion.npy"
    decoded, cleaned = Path(workdir) / "decoded-positions.npy", Path(workdir) / "cleaned-positions.npy"
    np.save(raw, np.ascontiguousarray(motion, dtype=np.float32))
    arguments = ["cleanup", str(raw), "--skeleton", str(skeleton), "--out", str(cleaned), "--raw-out", str(decoded)]
    if music_beats_s is not None:
        beats_path = Path(workdir) / "beats.json"
        beats_path.write_text(json.dumps({"beats_s": [float(b) for b in music_beats_s]}))
        arguments += ["--beats", str(beats_path)]
    text = _run(binary, arguments)
    positions = [np.load(path) for path in (decoded, cleaned)]
    for array in positions:
        if array.shape != (len(motion), 2, 22, 3):
            raise AudioCliError(f"`duodance cleanup` wrote {array.shape}, expected ({len(motion)}, 2, 22, 3)")
    try:
        report = json.loads(text)
    except json.JSONDecodeError as exc:
        raise AudioCliError(f"`duodance cleanup` printed unexpected output: {text[:200]!r}") from exc
    decoded_couple, cleaned_couple = (np.moveaxis(array, 1, 0).astype(np.float64) for array in positions)
    return CleanupResult(decoded_couple, cleaned_couple, report)


def version(binary: Path = DEFAULT_BINARY) -> str:
    """``duodance --version`` (for the dataset index: which implementation made the features)."""
    return _run(binary, ["--version"]).strip()


def available(binary: Path = DEFAULT_BINARY) -> bool:
    """Whether ``duodance features`` is implemented (its ``--help`` lists ``--set``)."""
    try:
        return "--set" in _run(binary, ["features", "--help"])
    except AudioCliError:
        return False

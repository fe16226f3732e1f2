"""DATASET_CARD.md and contact_sheet.png from a built dataset's index (numbers, not prose, vary)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from .audio_cli import DEFAULT_BINARY
from .cmu_salsa import METRES_PER_UNIT, take_pair_motion
from .constants import CMU_ACKNOWLEDGMENT, FPS
from .contact_sheet import render
from .kinematic_beats import beat_grid
from .pairing import DANCE_TEMPO_BPM, WARP_RATIO_RANGE

SHEET_TAKES = 3


def _minutes(pairs: list[dict]) -> float:
    return sum(p["frames"] for p in pairs) / FPS / 60


REPO = Path(__file__).resolve().parents[3]


def _features_line(binary: dict | None) -> str:
    """The binary by its path in the repository (`target/release/duodance`), not this machine's."""
    if binary is None:
        return "Features: none (built with `--skip-features`; real tracks need `duodance beats` and are absent)."
    file = Path(binary["file"]).resolve()
    shown = file.relative_to(REPO) if file.is_relative_to(REPO) else file
    return (f"Features: `{binary['version']}` at `{shown}` (sha256 `{binary['sha256'][:16]}…`); "
            "rebuild when the audio front-end changes.")


def card_text(index: dict, command: str) -> str:
    pairs = index["pairs"]
    lines = [
        f"# Dataset card: {index['name']}",
        "",
        f"Built {index['created_utc']} in {index['build_seconds']} s by `{command}` (from `model-export/`).",
        f"File `data/build/{index['npz']}` (sha256 `{index['npz_sha256']}`), index `{Path(index['npz']).stem}.json`",
        "(every audio file's sha256 is in it). Loader: `duodance_train.dataset.load_dataset`.",
        _features_line(index.get("features_binary")),
        "",
        "## Contents",
        "Two-person salsa (lead | follow, 524 values per frame at 30 fps, docs/contracts.md §2) from the",
        "14 CMU salsa takes (subjects 60 lead, 61 follow), each time-warped onto several pieces of music so",
        "that its foot-landing beats fall on the music's beats. Dance tempo rule (`pairing.dance_tempo`,",
        f"docs/contracts.md §2b): the music's tempo times the power of two (½, 1, 2) that puts it in "
        f"[{DANCE_TEMPO_BPM[0]:.0f}, {DANCE_TEMPO_BPM[1]:.0f}) bpm;",
        f"takes are warped by {WARP_RATIO_RANGE[0]}–{WARP_RATIO_RANGE[1]} × their speed to reach it.",
        f"Dancers in metres per their own BVH unit ({METRES_PER_UNIT['lead']:.3f} / "
        f"{METRES_PER_UNIT['follow']:.3f} m), first 3 frames dropped, lead foot glitches interpolated.",
        "",
        "| split | takes | pairs | synthetic | real | stretched real | minutes of paired motion | minutes of unique motion |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for split in ("train", "test"):
        chosen = [p for p in pairs if p["split"] == split]
        takes = sorted({p["take"] for p in chosen})
        unique = sum(index["takes"][t]["frames"] for t in takes) / FPS / 60
        lines.append(f"| {split} | {', '.join(takes)} | {len(chosen)} | "
                     f"{sum(p['source'] == 'synthetic' for p in chosen)} | {sum(p['source'] == 'real' for p in chosen)} | "
                     f"{sum(p['source'] == 'stretched' for p in chosen)} | "
                     f"{_minutes(chosen):.1f} | {unique:.1f} |")
    lines += ["", "Beat alignment: fraction of a pair's dance beats with a kinematic beat of the warped motion",
              "within 2 frames (re-detected by `kinematic_beats` around the dance tempo; target ≥ 0.8). The same",
              "detector placed the warp's anchors, so this checks the warp and the detector's consistency, not",
              "that the take's beats are the dancers' true beats (see the pause contrasts below).", "",
              "| split | source | pairs | mean | min | pairs ≥ 0.8 |", "|---|---|---|---|---|---|"]
    for split in ("train", "test"):
        for source in ("synthetic", "real", "stretched"):
            scores = [p["beat_alignment"] for p in pairs if p["split"] == split and p["source"] == source]
            if scores:
                lines.append(f"| {split} | {source} | {len(scores)} | {sum(scores) / len(scores):.3f} | "
                             f"{min(scores):.3f} | {sum(s >= 0.8 for s in scores)} |")
    lines += ["", "## Tempo histogram (pairs per 10 bpm of music tempo, and of dance tempo = music tempo × beat multiplier)",
              "", "| bpm | music: train | music: test | music: train, real or stretched | dance: train | dance: test |",
              "|---|---|---|---|---|---|"]
    music, dance, recorded = Counter(), Counter(), Counter()
    for p in pairs:
        music[(int(p["tempo_bpm"] // 10) * 10, p["split"])] += 1
        dance[(int(p["tempo_bpm"] * p["beat_multiplier"] // 10) * 10, p["split"])] += 1
        if p["source"] != "synthetic" and p["split"] == "train":
            recorded[int(p["tempo_bpm"] // 10) * 10] += 1
    for low in sorted({b for b, _ in music} | {b for b, _ in dance}):
        lines.append(f"| {low}–{low + 9} | {music[(low, 'train')]} | {music[(low, 'test')]} | {recorded[low]} | "
                     f"{dance[(low, 'train')]} | {dance[(low, 'test')]} |")
    from .tempo_sweep import SWEEP_BPM

    bands = sorted({int(bpm // 10) * 10 for bpm in SWEEP_BPM})  # the tempo sweep's
    empty = [low for low in bands if not music[(low, "train")]]
    lines += ["", f"Music bands from {bands[0]} to {bands[-1] + 9} bpm (the tempo sweep's) with no training pair: "
              f"{', '.join(f'{b}–{b + 9}' for b in empty) or 'none'}."]
    lines += ["", "## Kinematic beat grid per take", "",
              "Beat = foot landing (summed foot-speed minimum); count 1 = the beat after the pause whose arriving",
              "lead motion is left-footed. Pause contrast = arriving foot motion on the pause beats / on the",
              "others (1 = no pause visible); left/right contrast = lead left/right foot motion ratio on 1 vs 5.",
              "Median root distance: pelvis to pelvis, horizontal (README check: 0.61–0.85 m). FK error: largest",
              "distance between stored positions and FK of the stored rotations (contract: < 1 cm).",
              "", "| take | split | tempo (bpm) | beats | pause contrast | left/right contrast | median root distance (m) "
              "| FK error (m) | lead glitch frames repaired (60 fps) |", "|---|---|---|---|---|---|---|---|---|"]
    for take, info in sorted(index["takes"].items()):
        repaired = ", ".join(f"{a}–{b - 1}" for a, b in info["repaired_lead_frames_60fps"]) or "–"
        lines.append(f"| {take} | {info['split']} | {info['tempo_bpm']:.1f} | {info['beats']} | "
                     f"{info['pause_contrast']:.2f} | {info['left_right_contrast']:.2f} | "
                     f"{info['median_root_distance_m']:.3f} | {info['fk_max_error_m']:.1e} | {repaired} |")
    pause = [info["pause_contrast"] for info in index["takes"].values()]
    weak_one = sorted(t for t, info in index["takes"].items() if info["left_right_contrast"] < 1.5)
    lines += ["", f"Honestly: the pause is visible but weak (contrast {min(pause):.2f}–{max(pause):.2f}, the prototype "
              "found 0.6–0.9), so which beats are 4 and 8 is a majority vote over a take; the left-foot cue that "
              f"tells 1 from 5 is weak (< 1.5) in take(s) {', '.join(weak_one) or 'none'}."]
    hands = index["amc_take12_hands"]
    lines += ["", f"Hand holding, trial 12 on the original CMU skeletons (ASF/AMC): the closest lead–follow hands are "
              f"within 15 cm in {100 * hands['frames_within_15cm']:.1f}% of frames (median {hands['median_m']:.3f} m); "
              f"with the follower shifted by 2 s, {100 * hands['follower_shifted_2s_within_15cm']:.1f}% "
              "(README: 56%, median 0.14 m, 1–4% shifted)."]
    lines += ["", "## Music sources and licences", "",
              "| audio | source | split | tempo (bpm) | pairs | licence |", "|---|---|---|---|---|---|"]
    used = Counter(p["audio_id"] for p in pairs)
    real = [(k, a) for k, a in index["audio"].items() if a["source"] == "real"]
    for key, audio in real:
        lines.append(f"| {audio['file']} | real (../shared/music/tracks) | {audio['split']} | {audio['tempo_bpm']:.1f} "
                     f"| {used[key]} | {audio['license']} |")
    stretched = [a for a in index["audio"].values() if a["source"] == "stretched"]
    for track in sorted({a["stretched_from"] for a in stretched}):
        chosen = [a for a in stretched if a["stretched_from"] == track]
        targets = ", ".join(str(a["target_bpm"]) for a in sorted(chosen, key=lambda a: a["target_bpm"]))
        lines.append(f"| {track} stretched to {targets} bpm | stretched real (librosa phase vocoder, pitch kept) | "
                     f"{chosen[0]['split']} | {min(a['tempo_bpm'] for a in chosen):.1f}–{max(a['tempo_bpm'] for a in chosen):.1f} "
                     f"| {sum(used[k] for k, a in index['audio'].items() if a in chosen)} | {chosen[0]['license']} |")
    synth = [a for a in index["audio"].values() if a["source"] == "synthetic"]
    for split in ("train", "test"):
        chosen = [a for a in synth if a["split"] == split]
        if chosen:
            tempos = sorted({int(a["tempo_bpm"]) for a in chosen})
            seeds = sorted(a["seed"] for a in chosen)
            lines.append(f"| {len(chosen)} synthetic pieces | `synth_music` | {split} | {', '.join(map(str, tempos))} "
                         f"| {len(chosen)} | generated here (seeds {seeds[0]}–{seeds[-1]}) |")
    tracked = [(a["tempo_bpm"], a["tracked_tempo_bpm"]) for a in synth if "tracked_tempo_bpm" in a]
    if tracked:
        def heard_as(ratio: float) -> int:
            return sum(abs(heard / (ratio * t) - 1) < 0.04 for t, heard in tracked)

        same, double, half = heard_as(1.0), heard_as(2.0), heard_as(0.5)
        lines += ["", f"What `duodance beats` hears in the synthetic pieces (exact tempo known): the tempo within 4% in "
                  f"{same} of {len(tracked)}, double it in {double}, half of it in {half}, something else in "
                  f"{len(tracked) - same - double - half} (`tools/tracker_tempo_check.py`). An octave error inside "
                  "the rule's range leaves the dance tempo as it is; the `rhythm` features follow the tracker, so on "
                  "those pieces their beat is twice or half the music's."]
    lines += ["", "Real tracks are test material from Debian/PyPI packages: keep them beside the code with their",
              "attribution; they are not bundled into shipped models. Their beats come from `duodance beats`.",
              "", "## Refused or skipped pairings", ""]
    lines += [f"- {r}" for r in index["refused"]] or ["- none"]
    lines += ["", "## Licence and acknowledgment",
              "CMU Graphics Lab Motion Capture Database: free for all uses, may be included in commercial",
              "products, not resold directly, even converted. Requested acknowledgment:", "", f"> {CMU_ACKNOWLEDGMENT}",
              "", "![contact sheet](contact_sheet.png)", ""]
    return "\n".join(lines)


def write_card_and_sheet(npz_path: Path, target_dir: Path, config) -> None:
    index = json.loads(Path(npz_path).with_suffix(".json").read_text())
    command = "python -m duodance_train.dataset build" + (" --tiny" if "tiny" in index["name"] else "")
    binary = index.get("features_binary")
    if binary is None:
        command += " --skip-features"
    elif Path(binary["file"]).resolve() != DEFAULT_BINARY.resolve():
        command += f" --binary {binary['file']}"
    target_dir = Path(target_dir)
    target_dir.mkdir(parents=True, exist_ok=True)
    (target_dir / "DATASET_CARD.md").write_text(card_text(index, command))
    sheet = []
    for take in sorted(index["takes"])[:SHEET_TAKES]:
        motion, dancers = take_pair_motion(take, config.data_dir)
        sheet.append((take, motion, beat_grid(dancers["lead"].positions, dancers["follow"].positions)))
    render(sheet, target_dir / "contact_sheet.png")

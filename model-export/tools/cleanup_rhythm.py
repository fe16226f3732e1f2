"""Does the contact clean-up change the rhythm? Scores dance documents the service wrote, raw
(``duodance generate … --no-cleanup``) and cleaned (``duodance cleanup``), with the evaluation's
own rhythm measures: 5-s clips, step tempo within 5% of the music's, beat locking of foot
landings (pooled PLV), Bailando's beat-align score, and mean joint acceleration.

    .venv/bin/python tools/cleanup_rhythm.py RAW.json CLEAN.json [RAW2.json CLEAN2.json …]

The beats are those the service found in the song (``music.beats_s`` of the document). The last
line is cleaned minus raw over all clips with a paired bootstrap 95% interval (the same clips
resampled for both), as the evaluation compares matched and shuffled music.
"""

import json
import sys

import numpy as np

from duodance_train import metrics
from duodance_train import motion_tempo as tempo
from duodance_train.evaluation_scoring import cut_couple, rhythm_change


def clips_of(path: str, name: str):
    with open(path) as f:
        document = json.load(f)
    couple = np.stack([np.asarray(document["dancers"][role]["positions"], dtype=np.float64).reshape(-1, 22, 3)
                       for role in ("lead", "follow")])
    return cut_couple(name, couple, np.asarray(document["music"]["beats_s"]))


def scores(clips) -> dict:
    rhythm = [tempo.clip_rhythm(c.couple, c.beat_frames, c.music_bpm) for c in clips]
    return {
        "clips": len(clips),
        "tempo_fraction": round(tempo.tempo_fraction(rhythm), 3),
        "plv": round(tempo.pooled_plv(rhythm), 3),
        "bas": round(float(np.mean([metrics.beat_align_score(c.beat_frames, metrics.kinematic_velocity_minima(d))
                                    for c in clips for d in c.couple])), 3),
        "acceleration_m_s2": round(float(np.mean([metrics.mean_joint_acceleration(c.couple) for c in clips])), 2),
        "step_bpm": [round(r.motion_bpm, 1) for r in rhythm],
    }


def main(paths: list[str]) -> int:
    if len(paths) < 2 or len(paths) % 2:
        print(__doc__, file=sys.stderr)
        return 2
    pooled = {"raw": [], "cleaned": []}
    for raw, cleaned in zip(paths[::2], paths[1::2]):
        pair = {"raw": clips_of(raw, raw), "cleaned": clips_of(cleaned, raw)}
        for kind, clips in pair.items():
            pooled[kind] += clips
        print(json.dumps({"song": raw, **{k: scores(v) for k, v in pair.items()}}))
    print(json.dumps({"song": "all, pooled", **{k: {key: value for key, value in scores(v).items() if key != "step_bpm"}
                                               for k, v in pooled.items()}}))
    # Cleaned minus raw on the same clips, with the evaluation's paired bootstrap interval.
    change = rhythm_change(pooled["raw"], pooled["cleaned"])
    difference = {name: [round(d.estimate, 3), round(d.low, 3), round(d.high, 3)]
                  for name, (_, _, d) in (("tempo_fraction", change.tempo), ("plv", change.plv),
                                          ("acceleration_m_s2", change.acceleration))}
    print(json.dumps({"cleaned minus raw [estimate, 95% low, high]": difference}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

"""The server's copy of the music → dance tempo rule (`duodance_motion::beat_sync::dance_beats`) is
pinned by `tests/fixtures/contracts/dance-beats.json`; this test pins that file to the rule here."""

import json
from pathlib import Path

from duodance_train.pairing import dance_beats_golden

FIXTURE = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "contracts" / "dance-beats.json"


def test_the_fixture_is_the_rule_of_the_data_pipeline():
    assert json.loads(FIXTURE.read_text()) == dance_beats_golden(), (
        "the rule changed: rewrite the fixture (cd model-export/src && ../.venv/bin/python -c \"import json; "
        "from duodance_train.pairing import dance_beats_golden; open('../../tests/fixtures/contracts/dance-beats.json', "
        "'w').write(json.dumps(dance_beats_golden(), indent=1) + '\\n')\"), then bump the pipeline revision")


def test_the_range_is_half_open_and_beats_on_the_frame_grid_keep_their_tempo():
    cases = dance_beats_golden()["cases"]
    for name in ("18 frames apart, 100 bpm", "195 bpm on the frame grid"):
        assert cases[name]["dance_beats_s"] == cases[name]["music_beats_s"], name
    # 200 bpm heard at its tempo is danced as 200 bpm heard at half: at 100.
    assert cases["9 frames apart, 200 bpm: half time"]["dance_beats_s"] == cases["9 frames apart, 200 bpm: half time"][
        "music_beats_s"][0::2]
    # Single intervals of 97.5-bpm beats on the frame grid are mostly 18 frames: exactly 100 bpm.
    doubled = cases["97.5 bpm on the frame grid: double time"]
    assert len(doubled["dance_beats_s"]) == 2 * len(doubled["music_beats_s"]) - 1
    assert cases["30 bpm: no dance tempo"]["dance_beats_s"] is None

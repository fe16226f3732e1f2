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


def test_both_ends_of_the_range_are_danced_on_the_beat():
    cases = dance_beats_golden()["cases"]
    for name in ("18 frames apart, 100 bpm", "9 frames apart, 200 bpm"):
        assert cases[name]["dance_beats_s"] == cases[name]["music_beats_s"], name
    assert cases["30 bpm: no dance tempo"]["dance_beats_s"] is None

"""The dataset command (tiny mode) and the loader API the trainer uses."""

import json

import numpy as np
import pytest

from duodance_train import audio_cli, cmu_salsa
from duodance_train.constants import PAIR_DIMS
from duodance_train.dataset import Augmentation, DatasetError, load_dataset, main
from duodance_train.dataset_build import TRACKS, BuildConfig, build
from duodance_train.representation import mirror_pair, swap_dancers
from duodance_train.skeleton import load_skeleton_offsets

pytestmark = pytest.mark.skipif(not cmu_salsa.DEFAULT_DATA_DIR.exists(), reason="no CMU data")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    assert main(["build", "--tiny", "--skip-features", "--out", str(out)]) == 0
    return out / "duodance-salsa-v1-tiny.npz"


def test_tiny_build_loads_with_the_documented_fields(tiny):
    data = load_dataset(tiny)
    assert len(data.pairs) == 3
    for pair in data.pairs:
        assert pair.motion.dtype == np.float32 and pair.motion.shape[1] == PAIR_DIMS
        assert pair.source == "synthetic" and pair.features == {}
        assert 0.75 <= pair.warp_ratio <= 1.33
        assert np.all(np.diff(pair.music_beats_s) > 0)
        # The motion lasts as long as the music it was warped onto (within one beat).
        assert pair.motion.shape[0] / 30 <= pair.music_beats_s[-1] + 60 / pair.tempo_bpm + 1 / 30
    assert {p.take for p in data.split("test")} == {"06"}
    assert {p.take for p in data.split("train")} == {"10"}


def test_augmentation_flags(tiny):
    window = load_dataset(tiny).pairs[0].motion[:150]
    rng = np.random.default_rng(0)
    assert Augmentation().apply(window, rng) is window
    seen = {Augmentation(mirror=True, swap_dancers=True).apply(window, rng).tobytes() for _ in range(40)}
    expected = [window, mirror_pair(window), swap_dancers(window), swap_dancers(mirror_pair(window))]
    assert seen == {w.tobytes() for w in expected}


def test_splits_share_no_take_and_no_audio(tiny):
    index = json.loads(tiny.with_suffix(".json").read_text())
    by_split = {s: [p for p in index["pairs"] if p["split"] == s] for s in ("train", "test")}
    assert not {p["take"] for p in by_split["train"]} & {p["take"] for p in by_split["test"]}
    assert not {p["audio_id"] for p in by_split["train"]} & {p["audio_id"] for p in by_split["test"]}
    assert not set(TRACKS["train"]) & set(TRACKS["test"])
    assert {a["sha256"] for a in index["audio"].values() if a["split"] == "train"}.isdisjoint(
        {a["sha256"] for a in index["audio"].values() if a["split"] == "test"})


def test_full_config_holds_out_whole_takes():
    config = BuildConfig.full()
    assert set(config.takes["test"]) == {"06", "14"}
    assert not set(config.takes["train"]) & set(config.takes["test"])
    assert set(config.takes["train"]) | set(config.takes["test"]) == set(cmu_salsa.TAKES)
    assert not set(config.tempos["train"]) & set(config.tempos["test"])
    # Both encodings of one piece are in the same split.
    assert {t for t in TRACKS["train"] if "moo-moo" in t} == {t for t in TRACKS["train"] + TRACKS["test"] if "moo-moo" in t}


def test_checksum_and_version_are_checked(tiny, tmp_path):
    copy = tmp_path / tiny.name
    copy.write_bytes(tiny.read_bytes()[:-10] + b"0123456789")
    copy.with_suffix(".json").write_text(tiny.with_suffix(".json").read_text())
    with pytest.raises(DatasetError):
        load_dataset(copy)
    with pytest.raises(DatasetError):
        load_dataset(tmp_path / "missing.npz")


def test_skeleton_card_and_sheet_are_written(tiny):
    offsets = load_skeleton_offsets(tiny.parent / "skeleton.json")
    assert offsets["lead"].shape == (22, 3)
    # The lead (1.274 m per unit) is the taller dancer of the same DAZ figure.
    assert offsets["lead"][0, 1] > offsets["follow"][0, 1]
    card = (tiny.parent / "DATASET_CARD.md").read_text()
    assert "mocap.cs.cmu.edu" in card and "| test |" in card
    assert (tiny.parent / "contact_sheet.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_missing_binary_is_a_clear_error(tmp_path):
    config = BuildConfig.tiny(out_dir=tmp_path, binary=tmp_path / "no-such-duodance")
    with pytest.raises(audio_cli.AudioCliError, match="skip-features"):
        build(config)


BUILT_BINARIES = [b for b in (audio_cli.DEFAULT_BINARY, audio_cli.REPO_ROOT / "target" / "debug" / "duodance")
                  if audio_cli.available(b)]


@pytest.mark.skipif(not BUILT_BINARIES, reason="`duodance features` not built yet (release or debug)")
def test_features_of_every_pair_come_from_the_cli(tmp_path):
    npz = build(BuildConfig.tiny(out_dir=tmp_path, binary=BUILT_BINARIES[0]))
    for pair in load_dataset(npz).pairs:
        assert set(pair.features) == {"baseline", "mel", "rhythm"}
        assert pair.features["baseline"].shape == (pair.motion.shape[0], 35)
        assert pair.features["mel"].shape == (pair.motion.shape[0], 80)
        assert pair.features["rhythm"].shape == (pair.motion.shape[0], 8)


FAKE_DUODANCE = '''#!{python}
"""A stand-in for `duodance` with the contract's command line (docs/contracts.md §1)."""
import json, sys
import numpy as np, soundfile
DIMS = {{"baseline": 35, "mel": 80, "rhythm": 8}}
args = sys.argv[1:]
if args[:2] == ["features", "--help"]:
    print("Usage: duodance features AUDIO --set SET --out FILE")
elif args[0] == "features":
    info = soundfile.info(args[1])
    frames = 1 + round(info.duration * 15360) // 512
    np.save(args[args.index("--out") + 1], np.full((frames, DIMS[args[args.index("--set") + 1]]), 0.5, np.float32))
elif args[0] == "beats":
    duration = soundfile.info(args[1]).duration
    beats = list(np.arange(0.25, duration, 60 / 80.7))
    print(json.dumps({{"tempo_bpm": 80.7, "beats_s": beats, "duration_s": duration, "warnings": []}}))
elif args == ["--version"]:
    print("duodance 0.0.0-fake")
'''


GUITAR = "short_8s_latin_lmms_latin-guitar03.ogg"


def _build_with_fake_binary(tmp_path, name: str, **config):
    """Take 13 on the 8-s guitar track alone, through FAKE_DUODANCE."""
    import sys

    fake = tmp_path / "duodance"
    fake.write_text(FAKE_DUODANCE.format(python=sys.executable))
    fake.chmod(0o755)
    return load_dataset(build(BuildConfig({"train": ("13",), "test": ()}, {"train": (), "test": ()},
                                          {"train": (GUITAR,), "test": ()}, binary=fake, out_dir=tmp_path / "out",
                                          name=name, **config)))


def test_real_tracks_and_features_go_through_the_cli(tmp_path):
    track = GUITAR
    data = _build_with_fake_binary(tmp_path, "with-real")
    (pair,) = data.pairs
    assert pair.source == "real" and pair.audio == track
    assert pair.beat_multiplier == 2.0  # 80.7 bpm music danced at double time by a 165 bpm take
    assert pair.motion.shape[0] == pair.features["mel"].shape[0] == pair.features["baseline"].shape[0]
    # The pair is cut to the 8 s song (its feature frames: 1 + n // 512).
    assert pair.motion.shape[0] <= 1 + round(8.05 * 15360) // 512
    assert pair.motion.shape[0] >= 7.5 * 30


def test_training_tracks_are_stretched_to_fill_tempi_with_their_beats_mapped(tmp_path):
    data = _build_with_fake_binary(tmp_path, "stretched", stretch_bpm=(95, 200))
    original, stretched = sorted(data.pairs, key=lambda p: p.source)  # 200 bpm is beyond a 1.33 stretch
    assert (original.source, stretched.source) == ("real", "stretched")
    speed = 95 / original.tempo_bpm
    assert stretched.tempo_bpm == pytest.approx(95.0)
    assert np.allclose(stretched.music_beats_s, np.asarray(original.music_beats_s) / speed, atol=1e-4)
    assert stretched.beat_multiplier == 2.0  # 95 bpm music, danced at 190


def test_dataset_card_names_the_binary_by_its_repository_path():
    from duodance_train.dataset_card import REPO, _features_line

    inside = _features_line({"version": "duodance 0.1.0", "file": str(REPO / "target" / "release" / "duodance"), "sha256": "ab" * 32})
    outside = _features_line({"version": "duodance 0.1.0", "file": "/opt/duodance", "sha256": "ab" * 32})
    assert "at `target/release/duodance`" in inside and str(REPO) not in inside
    assert "at `/opt/duodance`" in outside

"""The evaluation end to end in --quick size: a tiny random model, synthetic songs, the report."""

import json
from pathlib import Path

import numpy as np
import pytest

from duodance_train import audio_cli
from duodance_train import evaluate as ev
from duodance_train import memorisation
from duodance_train.constants import FPS
from duodance_train.evaluation_report import sweep_shortfalls, write_report
from duodance_train.evaluation_scoring import (CLIP_FRAMES, EvaluationError, Performance, couple_positions, cut_clips,
                                               mean_joint_distance)
from duodance_train.evaluation_songs import Song, dance_beats_for, held_out_songs, training_clips
from duodance_train.sampler import ModelDir
from eval_synthetic import as_pair_motion, stepping_couple


def _song(name, bpm, seconds, dims, seed, source):
    frames = int(seconds * FPS) + 1
    couple, beats = stepping_couple(bpm, frames=frames, phase_frames=2.0)
    features = np.random.default_rng(seed).normal(size=(frames, dims)).astype(np.float32)
    return Song(name, source, features, beats / FPS, as_pair_motion(couple))


# The committed tiny test model (random init, `duodance-train goldens`): a real ONNX graph and
# manifest, not a dance model, so only the structure of the evaluation is checked with it.
TINY_MODEL = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "models" / "tiny-test"


@pytest.fixture(scope="module")
def tiny_model():
    return ModelDir.open(TINY_MODEL, threads=1)


def test_quick_evaluation_scores_every_row_and_writes_the_report(tiny_model, tmp_path):
    dims = len(tiny_model.normalizer.audio_mean)
    songs = [_song("take-a", 120.0, 10.0, dims, 1, "test-take music"),
             _song("take-b", 150.0, 10.0, dims, 2, "test-take music"),
             _song("synth-100", 100.0, 10.0, dims, 3, "unseen music")]
    songs[2] = Song(songs[2].name, songs[2].source, songs[2].features, songs[2].beats_s, None)
    reference = [clip for bpm in (110.0, 130.0, 160.0, 170.0)
                 for clip in cut_clips(Performance(
                     f"train-{bpm}", as_pair_motion(stepping_couple(bpm, frames=301)[0]),
                     stepping_couple(bpm, frames=301)[1] / FPS, "train"))]
    settings = ev.Settings(steps=2, guidances=(2.0, 0.0), seeds=2, song_seconds=10.0)
    # The library holds take-a itself: its real clips are at distance 0 from the training set.
    library = memorisation.clip_library([couple_positions(songs[0].real_motion)], CLIP_FRAMES)
    result = ev.run_evaluation(tiny_model, songs, reference, settings, progress=lambda _: None,
                               training_library=library)

    assert [r.label for r in result.memorisation] == [ev.REAL_LABEL, ev.row_label(2.0), ev.row_label(0.0)]
    real_nearest = result.memorisation[0]
    assert real_nearest.clips == 4 and real_nearest.p10_m < 1e-6 < real_nearest.median_m
    assert all(r.median_m > 0.05 for r in result.memorisation[1:])  # a random model copies nothing
    held_out = result.tables[ev.HELD_OUT_TABLE]
    assert [(r.label, len(r.fid_g_leading)) for r in held_out[:2]] == [(ev.REAL_LABEL, 3), (ev.row_label(2.0), 3)]
    assert set(result.tables) == {ev.HELD_OUT_TABLE, "unseen music", ev.ALL_TABLE}
    real = result.tables[ev.ALL_TABLE][0]
    assert real.label == ev.REAL_LABEL and real.clips == 4  # two 10-s takes → 2 clips each
    # The synthetic "real" couples step exactly on their beats: the detectors' ceiling is perfect.
    assert real.tempo_fraction == 1.0 and real.plv > 0.9
    assert [r.label for r in result.tables[ev.ALL_TABLE][1:]] == [ev.row_label(2.0), ev.row_label(0.0)]
    assert result.tables[ev.ALL_TABLE][1].clips == 6
    assert result.tables[ev.HELD_OUT_TABLE][1].clips == real.clips  # like with like
    assert np.isfinite(result.conditioning.with_vs_without_m)
    assert result.conditioning.seed_to_seed_m > 0  # two noises give two motions
    assert result.multimodality is not None and result.multimodality[0] > 0
    # Each song has its own noise: without music two songs of equal length would otherwise be
    # one motion repeated, and the no-music control would score a single sample.
    no_music = [result.generated[(s.name, 0.0, 0)] for s in songs]
    assert not np.allclose(no_music[0], no_music[1])

    report = tmp_path / "EVALUATION.md"
    write_report(result, report, tmp_path / "docs" / "eval", command="pytest", commit="test",
                    machine="test")
    text = report.read_text()
    assert "## Judged criteria" in text and "## Where the model falls short" in text
    assert ev.REAL_LABEL in text and "model, no music (audio_mask = 0)" in text
    assert "## Memorisation: distance to the nearest training clip" in text
    assert "## What makes FID_g" in text
    assert (tmp_path / "docs" / "eval" / "tempo.png").stat().st_size > 1000
    assert (tmp_path / "docs" / "eval" / "frames.png").stat().st_size > 1000


@pytest.mark.skipif(not audio_cli.available(audio_cli.DEFAULT_BINARY), reason="`duodance` release binary not built")
def test_with_the_clean_up_the_report_compares_the_served_dances_before_and_after_it(tiny_model, tmp_path):
    dims = len(tiny_model.normalizer.audio_mean)
    songs = [_song("take-a", 120.0, 10.0, dims, 1, "test-take music"),
             _song("take-b", 150.0, 10.0, dims, 2, "test-take music")]
    reference = cut_clips(Performance("train", songs[0].real_motion, songs[0].beats_s, "train"))
    settings = ev.Settings(steps=2, guidances=(2.0,), seeds=1, song_seconds=10.0)
    result = ev.run_evaluation(tiny_model, songs, reference, settings, progress=lambda _: None,
                               cleanup=lambda motion, song: audio_cli.cleanup(motion, TINY_MODEL / "skeleton.json", tmp_path,
                                                                                music_beats_s=song.music_beats_s))
    change = result.cleanup_change
    assert change.clips == result.tables[ev.HELD_OUT_TABLE][1].clips == 4
    # The cleaned side is what the model row scored; the decoded side is the same dance unclean.
    assert change.acceleration[1] == pytest.approx(result.tables[ev.HELD_OUT_TABLE][1].acceleration)
    assert change.acceleration[0] != change.acceleration[1]
    assert len(result.cleanup_reports) == 2
    write_report(result, tmp_path / "EVALUATION.md", tmp_path / "plots", command="pytest", commit="test", machine="test")
    text = (tmp_path / "EVALUATION.md").read_text()
    assert "## Contact clean-up: rhythm and smoothness as served, without → with it (4 clips" in text
    assert "| tempo within 5% |" in text and "| mean joint acceleration, m/s² |" in text


def test_a_noise_offset_draws_the_later_noises_of_each_song(tiny_model):
    dims = len(tiny_model.normalizer.audio_mean)
    songs = [_song("take-a", 120.0, 10.0, dims, 1, "test-take music"),
             _song("take-b", 150.0, 10.0, dims, 2, "test-take music")]
    reference = cut_clips(Performance("train", songs[0].real_motion, songs[0].beats_s, "train"))

    def generated(seeds, noise_offset):
        settings = ev.Settings(steps=2, guidances=(2.0,), seeds=seeds, song_seconds=10.0, noise_offset=noise_offset)
        return ev.run_evaluation(tiny_model, songs, reference, settings, progress=lambda _: None).generated

    both, later = generated(seeds=2, noise_offset=0), generated(seeds=1, noise_offset=1)
    for song in songs:  # the report's rows score seed 0: with an offset, a different draw
        np.testing.assert_array_equal(later[(song.name, 2.0, 0)], both[(song.name, 2.0, 1)])
        assert not np.allclose(later[(song.name, 2.0, 0)], both[(song.name, 2.0, 0)])
    with pytest.raises(EvaluationError):
        ev.Settings(steps=2, guidances=(2.0,), seeds=2, song_seconds=10.0, noise_offset=ev.NOISES_PER_SONG - 1)


def test_same_motion_has_zero_conditioning_distance_and_shifted_motion_does_not():
    couple, _ = stepping_couple(120.0)
    motion = as_pair_motion(couple)
    assert mean_joint_distance(motion, motion) == pytest.approx(0.0, abs=1e-12)
    # A rigid move of the whole couple is undone by the canonicalisation …
    moved = couple + np.array([1.0, 0.0, -2.0])
    assert mean_joint_distance(motion, as_pair_motion(moved)) == pytest.approx(0.0, abs=1e-9)
    # … a change of the dance is not.
    other = as_pair_motion(stepping_couple(150.0)[0])
    assert mean_joint_distance(motion, other) > 0.01


def test_clips_skip_music_without_beats():
    couple, beats = stepping_couple(120.0, frames=450)
    performance = Performance("p", as_pair_motion(couple), beats[beats < 150] / FPS, "x")
    clips = cut_clips(performance)
    assert [c.start_frame for c in clips] == [0]
    assert clips[0].music_bpm == pytest.approx(120.0)


def _dataset_pair(take, split, bpm, seconds, source="synthetic"):
    from duodance_train.dataset import Pair

    frames = int(seconds * FPS)
    couple, beats = stepping_couple(bpm, frames=frames)
    features = {"mel": np.zeros((frames, 80), np.float32), "rhythm": np.ones((frames, 8), np.float32)}
    return Pair(as_pair_motion(couple).astype(np.float32), features, beats / FPS, beats / FPS,
                np.arange(len(beats)) % 8 + 1, bpm, take, split, source, f"{take}-{bpm}.wav", 1.0, 1.0)


def test_songs_and_reference_come_from_the_dataset_splits():
    from duodance_train.dataset import Dataset

    pairs = [_dataset_pair("06", "test", bpm, 12.0) for bpm in (132, 147, 162, 177, 192)]
    pairs += [_dataset_pair("01", "train", bpm, 20.0) for bpm in (125, 170)]
    dataset = Dataset(pairs, {"takes": {"01": {"split": "train", "tempo_bpm": 163.6},
                                        "06": {"split": "test", "tempo_bpm": 163.9}}})
    pairs.append(_dataset_pair("14", "test", 150, 4.0, source="real"))  # too short: left out
    songs = held_out_songs(dataset, "mel+rhythm", max_songs=3, min_seconds=10.0)
    assert [s.name for s in songs] == ["take 06 on 06-132.wav (132 bpm)", "take 06 on 06-162.wav (162 bpm)",
                                       "take 06 on 06-192.wav (192 bpm)"]  # spread over the tempi
    assert songs[0].features.shape == (360, 88) and songs[0].real_motion is not None
    reference = training_clips(dataset, max_clips=5)
    assert len(reference) == 5 and all(c.performance == "01" for c in reference)


def test_slow_music_is_danced_at_double_time():
    beats = np.arange(0, 10, 60 / 90.0)  # 90 bpm
    dance = dance_beats_for(beats)
    assert np.median(np.diff(dance)) == pytest.approx(60 / 180.0)
    assert dance_beats_for(np.arange(0, 10, 60 / 160.0)).size == np.arange(0, 10, 60 / 160.0).size
    assert dance_beats_for(np.arange(0, 10, 60 / 115.0)).size == np.arange(0, 10, 60 / 115.0).size


def test_the_command_reports_a_missing_model_as_an_error(tmp_path, capsys):
    assert ev.main([str(tmp_path / "no-such-model"), "--quick"]) == 1
    assert "manifest.json" in capsys.readouterr().err


def test_the_report_quotes_the_models_tempo_sweep_and_says_when_there_is_none(tmp_path):
    link = lambda path: path.name  # noqa: E731
    assert "No tempo sweep on record" in sweep_shortfalls("m", link, tmp_path)[0]
    summary = {"model": [{"row": "60–69", "fails": ["sliding"]}],
               "model, served": [{"row": "60–69", "fails": ["tempo", "gap"]}, {"row": "70–79", "fails": []},
                                 {"row": "demo song", "fails": []}]}
    (tmp_path / "tempo-sweep-m.json").write_text(json.dumps(summary))
    lines = sweep_shortfalls("m", link, tmp_path)
    assert "(tempo-sweep-m.md)" in lines[0] and "`model, served`" in lines[0]
    assert "1 of 2 10-bpm bands and 1 of 1 extra songs" in lines[0]
    assert lines[1:] == ["  - 60–69: tempo, gap"]

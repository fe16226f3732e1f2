"""The tempo sweep: stretching keeps the time map it claims, and strict tempo tells a couple
stepping at the dance tempo from one stepping at its double."""

import json

import numpy as np
import pytest

from duodance_train import audio_cli, cmu_salsa, stretch, tempo_sweep
from duodance_train.constants import FPS, SAMPLE_RATE
from duodance_train.evaluation_scoring import Clip, Performance, cut_clips
from duodance_train.synth_music import synthesize, write_wav

REPO = audio_cli.REPO_ROOT
needs_data = pytest.mark.skipif(not cmu_salsa.DEFAULT_DATA_DIR.exists(), reason="no CMU data")
needs_binary = pytest.mark.skipif(not audio_cli.available(audio_cli.DEFAULT_BINARY),
                                  reason="`duodance` release binary not built")


def _envelope(path) -> np.ndarray:
    """Smoothed 10-ms energy envelope of a file (100 values per second)."""
    import soundfile

    samples, rate = soundfile.read(path, dtype="float32")
    hop = rate // 100
    energy = np.array([np.sum(samples[i:i + hop] ** 2) for i in range(0, len(samples) - hop, hop)])
    return np.convolve(energy, np.hanning(15), mode="same")  # 150 ms: the vocoder's smear


def _clicks(times_s, seconds: float) -> np.ndarray:
    """Short decaying noise bursts (drum-like) at ``times_s`` in silence, SAMPLE_RATE."""
    samples = np.zeros(int(seconds * SAMPLE_RATE), dtype=np.float32)
    n = int(0.04 * SAMPLE_RATE)
    burst = (np.random.default_rng(0).standard_normal(n) * np.exp(-np.arange(n) / (0.01 * SAMPLE_RATE))).astype(np.float32)
    for t in times_s:
        samples[int(t * SAMPLE_RATE):int(t * SAMPLE_RATE) + len(burst)] = 0.5 * burst
    return samples


def test_a_stretched_file_is_the_source_played_faster_with_its_beats_mapped(tmp_path):
    beats = np.arange(1.0, 7.5, 0.5)  # 120 bpm
    source = tmp_path / "source.wav"
    write_wav(source, _clicks(beats, 8.0))
    out = tmp_path / "fast.wav"
    seconds = stretch.stretch_file(source, 1.25, out)
    assert seconds == pytest.approx(8.0 / 1.25, abs=0.05)
    # the output's envelope is the source's played 1.25 times as fast, not as fast as before
    out_env, src_env = _envelope(out), _envelope(source)
    t = np.arange(len(out_env))

    def match(speed: float) -> float:
        return float(np.corrcoef(out_env, np.interp(t * speed, np.arange(len(src_env)), src_env))[0, 1])

    assert match(1.25) > 0.5 and match(1.25) > match(1.0) + 0.3


def test_a_ramp_maps_time_through_its_segments(tmp_path):
    source = tmp_path / "source.wav"
    write_wav(source, synthesize(100.0, 9.0, seed=6).samples)
    speeds = np.array([0.9, 1.0, 1.2, 1.4])
    knots = stretch.ramp_file(source, speeds, 2.0, tmp_path / "ramp.wav")
    assert knots.shape == (5, 2) and np.all(np.diff(knots, axis=0) > 0)
    # each segment lasts its source length over its speed, within the crossfades
    assert np.allclose(np.diff(knots[:, 1]), 2.0 / speeds, atol=0.05)


def test_the_sweep_tempi_avoid_the_rules_ends_and_the_ramp_keeps_one_multiplier():
    from duodance_train.pairing import DANCE_TEMPO_BPM, dance_multiplier

    bands = [int(bpm // 10) * 10 for bpm in tempo_sweep.SWEEP_BPM]
    assert sorted(set(bands)) == list(range(60, 200, 10)) and all(bands.count(b) == 2 for b in set(bands))
    ends = [end * octave for end in DANCE_TEMPO_BPM for octave in (0.5, 1.0, 2.0)]
    assert min(abs(bpm / end - 1) for bpm in tempo_sweep.SWEEP_BPM for end in ends) > 0.01
    ramp = np.linspace(*tempo_sweep.RAMP_BPM, 50)
    assert {dance_multiplier(bpm) for bpm in ramp} == {1.0}


@needs_data
def test_strict_tempo_holds_for_real_takes_and_fails_for_them_at_double_speed():
    from duodance_train.kinematic_beats import beat_grid

    pair, dancers = cmu_salsa.take_pair_motion("06")
    grid = beat_grid(dancers["lead"].positions, dancers["follow"].positions)
    clips = cut_clips(Performance("take 06", pair, grid.beat_frames / FPS, "test"))
    real = [tempo_sweep.score_clip(c, c.music_bpm) for c in clips]
    # the same motion twice as fast, against beats at the original dance tempo
    fast = pair[::2]
    beats_s = np.arange(0, len(fast) / FPS, 60.0 / grid.tempo_bpm)
    doubled = [tempo_sweep.score_clip(c, c.music_bpm) for c in cut_clips(Performance("x2", fast, beats_s, "test"))]
    assert np.mean([s.strict for s in real]) >= 0.4
    assert np.mean([s.strict for s in doubled]) <= 0.2
    assert np.median([s.landings_per_beat for s in doubled]) > tempo_sweep.LANDINGS_PER_BEAT[1]


@needs_data
def test_real_rows_per_band_score_each_pair_against_the_beats_it_was_warped_onto():
    from types import SimpleNamespace

    from duodance_train.kinematic_beats import beat_grid

    pair, dancers = cmu_salsa.take_pair_motion("14")
    grid = beat_grid(dancers["lead"].positions, dancers["follow"].positions)  # ~169 bpm
    on_beat = SimpleNamespace(tempo_bpm=grid.tempo_bpm, take="14", audio="own beats", motion=pair,
                              dance_beats_s=grid.beat_frames / FPS)
    # Music danced at double time: the band is the music's (half the dance tempo).
    double_time = SimpleNamespace(**{**vars(on_beat), "tempo_bpm": grid.tempo_bpm / 2})
    too_fast = SimpleNamespace(**{**vars(on_beat), "tempo_bpm": 250.0})
    rows = {row.label: row for row in tempo_sweep.real_band_rows([on_beat, double_time, too_fast])}
    band = int(grid.tempo_bpm // 10 * 10)
    assert set(rows) == {f"{band}–{band + 9}", f"{band // 2 // 10 * 10}–{band // 2 // 10 * 10 + 9}"}
    row = rows[f"{band}–{band + 9}"]
    assert row.clips >= 5 and row.strict >= 0.4 and row.plv > 0.15 and row.plv_gap.low > 0


@needs_binary
def test_the_quick_sweep_writes_a_report(tmp_path):
    out = tmp_path / "sweep.md"
    model = REPO / "tests" / "fixtures" / "models" / "tiny-test"
    assert tempo_sweep.main([str(model), "--quick", "--cleanup", "--threads", "1", "--out", str(out)]) == 0
    text = out.read_text()
    assert "## real" in text and "## model" in text and "## model, served" in text and "## Rust contact measures" in text
    assert "## model, decoded" in text
    assert "| 90–99 |" in text and "| 120–129 |" in text
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The summary the evaluation report quotes says what the report's "meets" column says.
    summary = json.loads(out.with_suffix(".json").read_text())
    assert set(summary) == {"model", "model, decoded", "model, served"}
    for table, rows in summary.items():
        for row in rows:
            meets = "yes" if not row["fails"] else "no: " + ", ".join(row["fails"])
            assert f"| {row['row']} |" in text and text.count(f"| {meets} |") >= 1, (table, row)


@needs_binary
def test_the_evaluation_cleans_dances_with_the_services_own_stage(tmp_path):
    from duodance_train.evaluation_report import _cleanup_table

    motion = np.load(REPO / "tests" / "fixtures" / "golden" / "song_20s" / "motion.npy")
    skeleton = REPO / "tests" / "fixtures" / "models" / "tiny-test" / "skeleton.json"
    result = audio_cli.cleanup(motion, skeleton, tmp_path)
    report = result.report
    assert result.decoded.shape == result.cleaned.shape == (2, len(motion), 22, 3)
    assert report["frames"] == len(motion) and report["cleaned"]["under_floor"] == 0.0
    assert result.cleaned[:, :, [7, 8, 10, 11], 1].min() >= -0.01  # the feet the report says are above the floor
    # The decoded dance is the clean-up's input: its floor measure is the report's raw one.
    feet_low = (result.decoded[:, :, [7, 8, 10, 11], 1] < -0.01).any(axis=2)
    assert report["raw"]["under_floor"] > 0.0 and feet_low.any()
    assert np.abs(result.decoded - result.cleaned).max() > 0.01
    table = "\n".join(_cleanup_table([report, report]))
    assert "| frames with partner capsules overlapping > 1 cm |" in table
    assert "Locked feet (the clean-up's own footplants" in table


@needs_binary
def test_features_of_a_recording_are_written_to_the_workdir_not_beside_it(tmp_path):
    before = sorted(p.name for p in tempo_sweep.MUSIC_DIR.iterdir())
    source = tempo_sweep.MUSIC_DIR / "short_6s_22k_mono_chromium-bsu_music-game.wav"
    song = tempo_sweep._song("x", "demo", source, np.arange(0.5, 6.0, 0.4), "mel+rhythm", audio_cli.DEFAULT_BINARY,
                             150.0, tmp_path)
    assert song.song.features.shape[1] == 88
    assert sorted(p.name for p in tempo_sweep.MUSIC_DIR.iterdir()) == before
    assert any(p.suffix == ".npy" for p in tmp_path.iterdir())

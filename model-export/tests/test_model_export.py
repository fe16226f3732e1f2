"""The exported model directory and the golden fixtures against the current code."""

import json
from pathlib import Path

import numpy as np
import pytest

from duodance_train.constants import CMU_ACKNOWLEDGMENT, feature_dims
from duodance_train.diffusion import cosine_alphas_cumprod
from duodance_train.export import ExportError, check_manifest_schema, sampler_defaults
from duodance_train.goldens import CASES, NOISE_SCALE, PREFIX_FRAMES
from duodance_train.presets import get_preset
from duodance_train.sampler import Constraints, EarlyGuidance, ModelDir, sample_song

REPO = Path(__file__).resolve().parents[2]
TINY = REPO / "tests" / "fixtures" / "models" / "tiny-test"
GOLDEN = REPO / "tests" / "fixtures" / "golden"


@pytest.fixture(scope="module")
def tiny():
    return ModelDir.open(TINY, threads=1)


def test_tiny_manifest_follows_the_contract(tiny):
    m = tiny.manifest
    dims = feature_dims(m["features"]["set"])
    assert m["format_version"] == 1 and m["features"]["dims"] == dims
    assert (m["features"]["sample_rate"], m["features"]["hop_length"], m["features"]["n_fft"], m["features"]["fps"]) == (15360, 512, 2048, 30)
    assert m["motion"] == {"fps": 30, "window_frames": 150, "overlap_frames": 75, "dims_per_dancer": 262,
                           "dancers": ["lead", "follow"], "skeleton": "skeleton.json"}
    assert [len(m["normalizer"][k]) for k in ("motion_mean", "motion_std", "audio_mean", "audio_std")] == [524, 524, dims, dims]
    np.testing.assert_allclose(m["diffusion"]["alphas_cumprod"], cosine_alphas_cumprod(1000), rtol=1e-12)
    context = {"audio_in": [-1, 150, 32], "audio_kv": [-1, 2, 2, 2, 150, 16]}  # the tiny preset: latent 32, 2 blocks, 2 heads
    assert m["graphs"]["audio_context"] == {"file": "audio_context.onnx", "inputs": {"audio": [-1, 150, dims], "audio_mask": [-1]},
                                            "outputs": context}
    assert m["graphs"]["denoiser"] == {"file": "denoiser.onnx", "inputs": {"x_t": [-1, 150, 524], "timestep": [-1], **context},
                                       "outputs": {"x0": [-1, 150, 524]}}
    assert m["training"]["acknowledgment"] == CMU_ACKNOWLEDGMENT
    assert set(m["sampler"]) == {"steps", "eta", "guidance"}
    for name in ("audio_context.onnx", "denoiser.onnx", "skeleton.json", "MODEL_CARD.md"):
        assert (TINY / name).exists()
    assert (TINY / "audio_context.onnx").stat().st_size + (TINY / "denoiser.onnx").stat().st_size < 1_000_000
    assert json.loads((TINY / "skeleton.json").read_text()) == json.loads((REPO / "model-export" / "data" / "skeleton.json").read_text())


@pytest.mark.parametrize("manifest", sorted((REPO / "server" / "models").glob("*/manifest.json")) + [TINY / "manifest.json"],
                         ids=lambda path: path.parent.name)
def test_every_shipped_manifest_follows_the_schema(manifest):
    check_manifest_schema(json.loads(manifest.read_text()))


def test_the_schema_check_names_the_broken_field():
    manifest = json.loads((TINY / "manifest.json").read_text())
    manifest["sampler"]["eta"] = 1.5
    with pytest.raises(ExportError, match="sampler/eta"):
        check_manifest_schema(manifest)
    manifest["sampler"]["eta"] = 0.0
    manifest["normalizer"]["motion_std"] = manifest["normalizer"]["motion_std"][:-1]
    with pytest.raises(ExportError, match="normalizer/motion_std"):
        check_manifest_schema(manifest)


def test_the_early_guidance_reaches_the_manifest_whole_or_not_at_all():
    import dataclasses

    preset = get_preset("default")
    assert "early_guidance" not in sampler_defaults(preset)
    early = dataclasses.replace(preset, sampler_early_guidance_min_t=832, sampler_early_guidance=5.75)
    block = sampler_defaults(early)
    assert block["early_guidance"] == {"min_t": 832, "weight": 5.75}
    assert EarlyGuidance.from_manifest(block) == EarlyGuidance(832, 5.75)
    for broken in (dataclasses.replace(preset, sampler_early_guidance=5.75),
                   dataclasses.replace(early, sampler_early_guidance_min_t=1000)):
        with pytest.raises(ExportError):
            sampler_defaults(broken)


def test_golden_index_lists_every_case_and_file():
    index = json.loads((GOLDEN / "index.json").read_text())
    assert set(index["cases"]) == set(CASES) and index["noise_scale"] == NOISE_SCALE
    for case in index["cases"].values():
        for entry in case["files"].values():
            array = np.load(GOLDEN / case["dir"] / entry["file"])
            assert list(array.shape) == entry["shape"] and str(array.dtype) == entry["dtype"]
        assert case["sensitivity"] < 1e-4


@pytest.mark.parametrize("name", ["single_window_eta", "song_20s", "prefix", "reactive", "early_guidance"])
def test_goldens_match_the_current_sampler(tiny, name):
    """The stored expected motion is what this code computes from the stored inputs (stale
    fixtures would make the Rust parity test chase an old sampler)."""
    case = json.loads((GOLDEN / "index.json").read_text())["cases"][name]
    load = lambda key: np.load(GOLDEN / case["dir"] / case["files"][key]["file"])  # noqa: E731
    noise = load("noise").astype(np.float32) / NOISE_SCALE
    step_noise = load("step_noise").astype(np.float32) / NOISE_SCALE if case["eta"] > 0 else None
    constraints = Constraints(prefix=load("prefix") if "prefix" in case["files"] else None,
                              lead=load("lead") if "lead" in case["files"] else None)
    early = case.get("early_guidance")
    result = sample_song(tiny.denoiser, load("audio_features"), tiny.normalizer, tiny.alphas_cumprod, steps=case["steps"],
                         guidance=case["guidance"], eta=case["eta"], noise=noise, step_noise=step_noise, constraints=constraints,
                         early_guidance=EarlyGuidance(early["min_t"], early["weight"]) if early else None)
    expected = load("motion")
    assert result.motion.shape == expected.shape == (case["frames"], 524)
    assert np.abs(result.motion - expected).max() / np.abs(expected).max() < 1e-5
    if name == "prefix":
        np.testing.assert_allclose(expected[:PREFIX_FRAMES], load("prefix"), atol=1e-5)
    if name == "reactive":
        np.testing.assert_allclose(expected[:, :262], load("lead"), atol=1e-5)

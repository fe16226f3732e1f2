"""The command line end to end on the synthetic stand-in: train, resume, export, sample."""

import json
from pathlib import Path

import numpy as np

from duodance_train.cli import main

REPO = Path(__file__).resolve().parents[2]


def test_train_resume_export_sample(tmp_path, capsys):
    checkpoint = tmp_path / "tiny.pt"
    common = ["--minutes", "1", "--synthetic", "--threads", "1"]
    main(["train", "--preset", "tiny", "--features", "mel", "--max-steps", "2", "--checkpoint", str(checkpoint), *common])
    main(["train", "--resume", str(checkpoint), "--max-steps", "3", *common])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["step"] == 3
    assert checkpoint.with_suffix(".loss.png").stat().st_size > 0

    model_dir = tmp_path / "model"
    main(["export", str(checkpoint), "--out", str(model_dir), "--name", "tiny-cli"])
    manifest = json.loads((model_dir / "manifest.json").read_text())
    assert manifest["version"] == "tiny-cli-3" and manifest["training"]["steps"] == 3
    assert "default" not in manifest  # only --default marks the model a server falls back to
    assert {p.name for p in model_dir.iterdir()} >= {"manifest.json", "audio_context.onnx", "denoiser.onnx", "skeleton.json", "MODEL_CARD.md", "loss.png"}

    main(["export", str(checkpoint), "--out", str(tmp_path / "marked"), "--name", "tiny-cli", "--default"])
    assert json.loads((tmp_path / "marked" / "manifest.json").read_text())["default"] is True

    features = REPO / "tests" / "fixtures" / "golden" / "song_20s" / "audio_features.npy"
    out = tmp_path / "motion.npy"
    main(["sample", str(model_dir), str(features), "--out", str(out), "--steps", "2", "--threads", "1"])
    motion = np.load(out)
    assert motion.shape == (601, 524) and np.all(np.isfinite(motion))

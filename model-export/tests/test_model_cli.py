"""The command line end to end on the synthetic stand-in: train, resume, export, sample."""

import json
from pathlib import Path

import numpy as np
import pytest

from duodance_train.cli import main
from duodance_train.train import TrainState

REPO = Path(__file__).resolve().parents[2]


def test_train_resume_export_sample(tmp_path, capsys):
    checkpoint = tmp_path / "tiny.pt"
    common = ["--minutes", "1", "--synthetic", "--threads", "1"]
    main(["train", "--preset", "tiny", "--features", "mel", "--max-steps", "2", "--checkpoint", str(checkpoint), *common])
    main(["train", "--resume", str(checkpoint), "--max-steps", "3", "--loss-weight", "joint_affinity=0.5", *common])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["step"] == 3
    # a retuned term is part of the checkpoint: the next resume trains with it too
    assert TrainState.load(checkpoint).preset.losses.joint_affinity == 0.5
    main(["train", "--resume", str(checkpoint), "--max-steps", "4", "--lr", "2e-5", *common])
    resumed = TrainState.load(checkpoint)  # the optimiser takes the preset's rate, not its saved one
    assert resumed.preset.lr == 2e-5 and {g["lr"] for g in resumed.optimizer.param_groups} == {2e-5}
    assert resumed.preset.losses.joint_affinity == 0.5
    main(["train", "--resume", str(checkpoint), "--anneal-to-step", "6", *common])  # runs to step 6, not max_steps
    annealed = TrainState.load(checkpoint)
    assert annealed.step == 6 and (annealed.preset.lr_decay_from, annealed.preset.lr_decay_to) == (4, 6)
    assert [annealed.preset.lr_at(s) for s in (3, 4, 5, 6)] == pytest.approx([2e-5, 2e-5, 1e-5, 0.0])
    assert {g["lr"] for g in annealed.optimizer.param_groups} == {0.0}
    with pytest.raises(SystemExit, match="already at step 6"):
        main(["train", "--resume", str(checkpoint), "--anneal-to-step", "5", *common])
    assert checkpoint.with_suffix(".loss.png").stat().st_size > 0
    # a run fine-tuned from it starts at its step and names it
    tuned = tmp_path / "tuned.pt"
    main(["train", "--fine-tune", str(checkpoint), "--checkpoint", str(tuned), "--max-steps", "7", *common])
    assert TrainState.load(tuned).fine_tuned_from["step"] == 6 and TrainState.load(tuned).step == 7
    with pytest.raises(SystemExit, match="pick one"):
        main(["train", "--fine-tune", str(checkpoint), "--resume", str(tuned), *common])
    main(["slim", str(tuned), "--out", str(tmp_path / "tuned-slim.pt")])
    assert TrainState.load(tmp_path / "tuned-slim.pt").step == 7

    model_dir = tmp_path / "model"
    main(["export", str(checkpoint), "--out", str(model_dir), "--name", "tiny-cli"])
    manifest = json.loads((model_dir / "manifest.json").read_text())
    assert manifest["version"] == "tiny-cli-6-g2" and manifest["training"]["steps"] == 6
    assert "default" not in manifest  # only --default marks the model a server falls back to
    assert {p.name for p in model_dir.iterdir()} >= {"manifest.json", "audio_context.onnx", "denoiser.onnx", "skeleton.json", "MODEL_CARD.md", "loss.png"}

    main(["export", str(checkpoint), "--out", str(tmp_path / "marked"), "--name", "tiny-cli", "--default",
          "--steps", "7", "--guidance", "4", "--early-guidance", "700:9"])
    marked = json.loads((tmp_path / "marked" / "manifest.json").read_text())
    assert marked["default"] is True and manifest["sampler"]["steps"] != 7
    assert marked["sampler"] == {**manifest["sampler"], "steps": 7, "guidance": 4.0,
                                 "early_guidance": {"min_t": 700, "weight": 9.0}}

    features = REPO / "tests" / "fixtures" / "golden" / "song_20s" / "audio_features.npy"
    out = tmp_path / "motion.npy"
    main(["sample", str(model_dir), str(features), "--out", str(out), "--steps", "2", "--threads", "1"])
    motion = np.load(out)
    assert motion.shape == (601, 524) and np.all(np.isfinite(motion))


def test_an_unknown_or_malformed_loss_weight_is_refused(tmp_path, capsys):
    common = ["train", "--preset", "tiny", "--synthetic", "--minutes", "1", "--max-steps", "1",
              "--checkpoint", str(tmp_path / "x.pt")]
    with pytest.raises(SystemExit):
        main([*common, "--loss-weight", "joint_affinity"])
    assert "expected NAME=VALUE" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="unknown loss term.*'spin'"):
        main([*common, "--loss-weight", "spin=1"])
    assert not (tmp_path / "x.pt").exists()

"""Switches a training checkpoint to the gated x0 skip (presets.Preset.x0_skip) so that `train
--resume` fine-tunes it: same weights, zero gates (the same function), the AdamW moments of every
existing parameter kept (the gate's parameters come last and start without moments).

    cd model-export/src && PYTHONPATH=. ../.venv/bin/python ../tools/add_x0_skip.py IN.pt OUT.pt
"""

import dataclasses
import sys
from pathlib import Path

import torch

from duodance_train.model import DuetDenoiser
from duodance_train.train import TrainState, feature_dims, make_optimizer


def main(source: Path, target: Path) -> None:
    state = TrainState.load(source)
    if state.preset.x0_skip:
        sys.exit(f"{source} has the x0 skip already")
    preset = dataclasses.replace(state.preset, x0_skip=True)
    dims = feature_dims(state.feature_set)

    def widened(network: DuetDenoiser) -> DuetDenoiser:
        new = DuetDenoiser(preset, dims)
        missing, unexpected = new.load_state_dict(network.state_dict(), strict=False)
        assert not unexpected and all(name.startswith("x0_skip.") for name in missing), (missing, unexpected)
        return new

    model = widened(state.model)
    ema = widened(state.ema).eval().requires_grad_(False)
    optimizer = make_optimizer(model, preset)
    saved = state.optimizer.state_dict()
    saved["param_groups"][0]["params"] = list(range(len(list(model.parameters()))))
    optimizer.load_state_dict(saved)
    TrainState(model, optimizer, preset, state.feature_set, state.normalizer, state.dataset, state.dataset_sha256,
               state.step, state.minutes, state.history, state.seed, ema, state.ema_steps).save(target)
    print(f"{target}: step {state.step}, x0 skip added ({sum(p.numel() for p in model.x0_skip.parameters())} parameters)")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]))

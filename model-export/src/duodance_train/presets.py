"""Named hyperparameter presets. Every knob of the model, the losses, training and the default
sampler lives here, visible, with a one-line reason; nothing else hard-codes one.

`tiny` exists for tests, CI and the HTTP tests (trains and exports in about a minute, < 1 MB ONNX).
`default` is sized for the 2-core CPU the server runs on: a 3-minute song is K = 71 windows × 2
guidance rows per DDIM step, so ORT time per 150-frame row × rows × steps must stay under
180 s / 3 (RTF ≥ 3). See benchmarks/python-reference.md for the measured trade-off.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class LossWeights:
    """Weights of the training loss terms (losses.py). InterGen's values unless noted."""

    simple: float = 1.0  # MSE on the normalised 524-d x0 (all channels)
    velocity: float = 30.0  # joint velocity from position differences (InterGen VEL)
    foot_contact: float = 30.0  # foot joints still where the ground truth says contact (InterGen FC)
    bone_length: float = 10.0  # bone lengths from positions match the target's (InterGen BL)
    distance_map: float = 3.0  # lead–follow joint distances below 1 m (InterGen DM)
    # lead–follow joint pairs the data has within 15 cm keep that distance (InterGen JA's weight;
    # without it the default's hand contact was 6% against the data's 18%)
    joint_affinity: float = 3.0
    # a joint of one dancer no nearer a bone of the other than the data has it, within 5 cm (ours).
    # Weight 10 because without it the default's training penetrated on 2.3–3.8% of frames (data
    # 0.4%); 1,000 steps at weight 10 brought that to 0.6%, weight 3 did not (benchmarks/inference.md,
    # "Checkpoint to checkpoint")
    separation: float = 10.0
    # the partners' body capsules (constants.BODY_CAPSULES) overlap no deeper than the data's (ours):
    # joints alone missed what a mesh shows, bodies passing through on 12–30% of generated frames
    # against 6.2% in the real takes. Weight 3: at 10 it was a fifth of the fine-tuning loss on
    # its first batches, more than every other partner term together
    capsule_overlap: float = 3.0
    # foot joints no lower than the data's, which stands on y = 0 (ours): generated feet sank
    # 2–21 cm on 6–23% of frames
    floor: float = 30.0
    relative_orientation: float = 0.01  # lead–follow relative heading (InterGen RO)
    acceleration: float = 0.01  # (m/s²)² of joint acceleration error: against jitter (tempo prototype)
    contact_label: float = 1.0  # BCE-like L2 on the 4 contact channels per dancer, in [0, 1] units


@dataclass(frozen=True)
class Preset:
    name: str
    # --- denoiser (model.py) ---
    latent: int  # width of every token (per dancer, per frame)
    blocks: int  # shared InterGen blocks (self + cross + mutual attention + FF)
    heads: int  # attention heads; latent / heads = head width (must be even for rotary)
    ff_mult: int  # feed-forward hidden width = ff_mult × latent
    audio_layers: int  # transformer layers of the audio encoder
    dropout: float  # dropout on the residual and feed-forward paths (training only; none on attention weights)
    # --- diffusion (diffusion.py) ---
    train_steps: int = 1000  # diffusion steps of the cosine schedule
    cond_drop: float = 0.25  # probability a training window sees the null audio (CFG)
    # --- training (train.py) ---
    batch: int = 32  # windows per optimiser step
    lr: float = 1e-4  # AdamW learning rate (thesis)
    # Cosine decay of the rate from `lr` at step lr_decay_from to 0 at step lr_decay_to (both 0:
    # a constant rate). At a constant 2e-4 the last-step weights of the default swung between
    # checkpoints by more than the evaluation's margins (FID_k 29 → 76 in 645 steps); a run that
    # ends at rate 0 ends on weights that stopped moving. Set by `train --anneal-to-step`.
    lr_decay_from: int = 0
    lr_decay_to: int = 0
    weight_decay: float = 0.01  # AdamW weight decay
    grad_clip: float = 1.0  # max gradient norm
    max_steps: int = 100_000  # optimiser steps unless the --minutes budget ends first
    log_every: int = 25  # steps between loss-curve points
    # Exponential moving average of the weights, which export ships by default (EDGE and MDM
    # sample from an EMA too). Its horizon, 1 / (1 − decay) = 1,000 steps, is 20 min of one-core
    # training: short enough to follow a session-long run, long enough to average out the
    # checkpoint-to-checkpoint swing measured on the default model (hand contact 9–22% between
    # steps 11,692 and 13,661).
    ema_decay: float = 0.999
    checkpoint_minutes: float = 10.0  # wall-clock minutes between checkpoints (a CPU step takes seconds)
    bf16: bool = False  # bf16 autocast: at latent 128 it was slower than fp32 on this CPU (1.20 vs 1.08 s/step, batch 16)
    mirror_prob: float = 0.5  # left/right mirrored windows (roles kept): doubles the 7.6 min of data
    losses: LossWeights = field(default_factory=LossWeights)
    geometric_max_t: int = 700  # geometric loss terms only for t ≤ this (InterGen's T_BAR)
    # the joint affinity (the hold) for t ≤ this, i.e. at every level: at 30 DDIM steps the hold
    # and the tempo are both settled by the steps above t = 850 (benchmarks/inference.md, "when
    # guidance acts").
    joint_affinity_max_t: int = 1000
    # A learned, timestep-gated skip from x_t to the output: x0 = F + g(t) ⊙ (x_t − F), with
    # g = a linear map of the timestep embedding to one gate per channel (zero-initialised, so a
    # checkpoint switched to it starts as the same function: tools/add_x0_skip.py). At low noise
    # x_t already is x0 up to a little noise, and without the skip the 128-wide tokens must rebuild
    # its detail: the x0 prediction from t = 10 kept 88% of the real joint speed
    # (benchmarks/inference.md, "Where the energy goes"). EDM's fixed skip failed here because it
    # passes the noise through at every level; this one learns where to open.
    x0_skip: bool = False
    # --- default sampler written into the manifest (docs/contracts.md §5) ---
    sampler_steps: int = 50  # DDIM steps
    sampler_eta: float = 0.0  # 0 = deterministic given the initial noise
    sampler_guidance: float = 2.0  # classifier-free guidance weight
    # A stronger weight for the steps with t ≥ this min_t (manifest `sampler.early_guidance`;
    # sampler.EarlyGuidance); None: the one weight at every step. Set at export (`--early-guidance`).
    sampler_early_guidance_min_t: int | None = None
    sampler_early_guidance: float | None = None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(values: dict) -> "Preset":
        """The inverse of to_dict. Fields this code lacks are refused by name: a checkpoint written
        by other code (an experiment's knob) would otherwise resume as a different model. Fields
        added since the checkpoint was written take their defaults."""
        values = dict(values)
        for cls, given, where in ((Preset, values, "preset"), (LossWeights, values.get("losses", {}), "preset.losses")):
            unknown = sorted(set(given) - {f.name for f in dataclasses.fields(cls)})
            if unknown:
                raise ValueError(f"{where} has fields this model-export does not know: {unknown} "
                                 "(written by other code; check it out to load this checkpoint)")
        values["losses"] = LossWeights(**values["losses"])
        return Preset(**values)

    def lr_at(self, step: int) -> float:
        """The learning rate of optimiser step `step` (0-based: the step that makes state.step
        step + 1): `lr`, or on the cosine from `lr` to 0 between lr_decay_from and lr_decay_to."""
        if self.lr_decay_to <= self.lr_decay_from or step < self.lr_decay_from:
            return self.lr
        done = min(1.0, (step - self.lr_decay_from) / (self.lr_decay_to - self.lr_decay_from))
        return 0.5 * self.lr * (1 + math.cos(math.pi * done))

    def with_loss_weights(self, overrides: dict[str, float]) -> "Preset":
        """This preset with some loss weights changed (`train --loss-weight NAME=VALUE`): how a
        resumed run retunes a term. The change lands in the checkpoint's preset, so every later
        resume keeps it. Unknown names are refused, listing the known ones."""
        known = {f.name for f in dataclasses.fields(LossWeights)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"unknown loss term(s) {unknown}; known: {sorted(known)}")
        return dataclasses.replace(self, losses=dataclasses.replace(self.losses, **overrides))


PRESETS: dict[str, Preset] = {
    "tiny": Preset(
        name="tiny",
        latent=32,  # ≈ 70 k params: the ONNX file stays well under 1 MB
        blocks=2,  # two blocks so the block stacking is exercised
        heads=2,  # head width 16
        ff_mult=2,
        audio_layers=2,  # the design's 2-layer encoder, just narrow
        dropout=0.0,  # tests compare train and eval outputs
        batch=8,
        lr=1e-3,  # a tiny model tolerates (and needs) a larger rate to move within a minute
        log_every=5,
        sampler_steps=10,  # the HTTP tests want a dance in well under a second
        sampler_guidance=2.0,
    ),
    "default": Preset(
        name="default",
        latent=128,  # 2.36 M params, 0.95 GFLOP per 150-frame row (latent 256: 9.2 M, 3.7 GFLOP)
        blocks=4,
        heads=4,  # head width 32
        ff_mult=4,
        audio_layers=2,
        dropout=0.0,  # CPU dropout masks cost ~40% of a step, and a few thousand steps on 60 min of pairs under-fit anyway
        batch=16,  # 1.1 s/step on 2 cores; at a fixed CPU budget more small steps beat fewer large ones early on
        lr=2e-4,  # small model, short CPU budget: twice the thesis rate
        sampler_steps=30,  # 3-min song: 142 rows × 30 steps × 0.95 GFLOP = 4.0 TFLOP (RTF 3 needs ≈ 68 GFLOP/s)
        sampler_guidance=1.5,  # the tempo prototype jittered more at guidance 2
    ),
}


def get_preset(name: str) -> Preset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; known: {sorted(PRESETS)}") from None

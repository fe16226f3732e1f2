"""The DuoDance denoiser: one network shared by both dancers (InterGen style), conditioned on music.

Per diffusion step it maps the noisy pair motion to a prediction of the clean motion:

    x_t [B, 150, 524] (lead | follow), timestep [B], audio [B, 150, A], audio_mask [B] → x0 [B, 150, 524]

in two halves (`forward` = `denoise(encode_audio(…))`, exported as two ONNX graphs): `encode_audio`
computes everything that depends only on the music (the audio encoder, the null-audio switch, the
per-frame audio token `audio_in` and every block's cross-attention keys and values), once per
window of a song; `denoise` is the per-step rest. Sampling with S DDIM steps runs the first half
once instead of S times (docs/contracts.md §4).

Layout of one block (applied to each dancer with the partner as context, weights shared):

    h0 = MotionIn(x_dancer) + role + AudioIn(audio_tokens)   the music of frame i added to frame i

    h = h + SelfAttn(FiLM(LN(h), t))                    rotary positions, over the dancer's own frames
    h = h + CrossAttn(FiLM(LN(h), t), audio_tokens)     rotary on both sides: frames are time-aligned
    h = h + MutualAttn(FiLM(LN(h), t), LN(partner))     the partner's tokens from before this block
    h = h + FeedForward(FiLM(LN(h), t))

Both dancers go through a block in one call: their tokens are stacked along the batch as
[lead; follow] with the partner stack [follow; lead], which is exactly `h_a = block(h_a, h_b)`,
`h_b = block(h_b, h_a)` on the pre-block values. A learned role embedding (lead/follow) is added to
the input tokens: salsa roles are not interchangeable, and without it a shared network would be
exactly swap-equivariant and could not learn who turns whom.

Why the music is also added frame by frame: motion and audio are aligned at 30 fps, and a step
must land on *this* frame's beat. Cross-attention alone has to learn that alignment from the rotary
phases before the music can steer anything; the first model trained that way (1,150 CPU steps)
stepped at 168 bpm whatever the music (EVALUATION.md, commit 03ec98f). Adding the encoded audio of
frame i to the tokens of frame i gives the beat phase a direct path from the first step; the
cross-attention stays for context a few beats away (EDGE, InterGen).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from .constants import DIMS_PER_DANCER, WINDOW_FRAMES
from .presets import Preset


class Rotary(nn.Module):
    """Rotary positional embedding over the 150 frames of a window (Su et al., RoFormer).

    Rotates each (even, odd) pair of a head's channels by an angle proportional to the frame index,
    so attention scores depend on the frame *difference*: a beat two frames away looks the same
    wherever it falls in the window.

    Written as `x·cos + (x @ turn)·sin`, with per-channel tables (each pair's angle twice) and a
    fixed ±1 matrix that turns every pair by 90°, rather than with even/odd strided slices: the same
    products and sums, but the exported graph has no strided Slice/Stack per call, which took 9–13%
    of the shipped denoiser's step on ONNX Runtime (benchmarks/inference.md, "The exported graph:
    revision 2").
    """

    def __init__(self, head_dim: int, frames: int = WINDOW_FRAMES, base: float = 10_000.0):
        super().__init__()
        assert head_dim % 2 == 0, "rotary needs an even head width"
        inv_freq = base ** (-torch.arange(0, head_dim, 2, dtype=torch.float32) / head_dim)
        angles = torch.arange(frames, dtype=torch.float32)[:, None] * inv_freq[None, :]  # (T, hd/2)
        pair_angles = angles.repeat_interleave(2, dim=-1)  # (T, hd): θ0, θ0, θ1, θ1, …
        self.register_buffer("cos", pair_angles.cos(), persistent=False)
        self.register_buffer("sin", pair_angles.sin(), persistent=False)
        turn = torch.zeros(head_dim, head_dim)  # (x @ turn)[2i] = −x[2i+1], (x @ turn)[2i+1] = x[2i]
        pairs = torch.arange(0, head_dim, 2)
        turn[pairs + 1, pairs] = -1.0
        turn[pairs, pairs + 1] = 1.0
        self.register_buffer("turn", turn, persistent=False)

    def forward(self, x: torch.Tensor, scale: float = 1.0) -> torch.Tensor:
        """x: (B, nh, frames, hd) → same shape, rotated and multiplied by `scale` (folded into the
        tables: the attention's 1/√hd costs no pass of its own over the queries)."""
        return x * (self.cos * scale) + (x @ self.turn) * (self.sin * scale)


class Attention(nn.Module):
    """Multi-head attention of `x` over `context` (self-attention when context is x), rotary on
    queries and keys: every sequence here is one window's 150 frames, aligned in time.

    No dropout on the attention weights: on CPU, drawing the (B, heads, 150, 150) masks took half
    of a training step's forward pass (torch profiler, default preset, batch 16), and it forces
    scaled_dot_product_attention off its fused kernel. Residual and feed-forward dropout remain."""

    def __init__(self, width: int, heads: int):
        super().__init__()
        self.heads = heads
        self.query = nn.Linear(width, width)
        self.key_value = nn.Linear(width, 2 * width)
        self.out = nn.Linear(width, width)
        self.rotary = Rotary(width // heads)

    def forward(self, x: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """x: (B, T, C), context: (B, T, C) → (B, T, C)."""
        return self.attend(x, *self.keys_values(context))

    def keys_values(self, context: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """context: (B, T, C) → keys (rotary applied) and values, (B, nh, T, hd) each. Split from
        `attend` so that keys and values of a context that does not change between calls (the
        music, across DDIM steps) can be computed once."""
        B, _, C = context.shape
        k, v = self.key_value(context).split(C, dim=-1)
        k = k.reshape(B, -1, self.heads, C // self.heads).transpose(1, 2)  # (B, nh, T, hd)
        v = v.reshape(B, -1, self.heads, C // self.heads).transpose(1, 2)  # (B, nh, T, hd)
        return self.rotary(k), v

    def attend(self, x: torch.Tensor, k: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """x: (B, T, C); k, v: (B, nh, T, hd) from `keys_values` → (B, T, C)."""
        B, T, C = x.shape
        head_dim = C // self.heads
        q = self.query(x).view(B, T, self.heads, head_dim).transpose(1, 2)  # (B, nh, T, hd)
        # The softmax scale 1/√hd rides on the queries' rotation; scale=1.0 then exports as a
        # constant that ONNX Runtime folds away (the default scale exports as a Shape → Sqrt chain
        # and a multiplication of both q and k at every call).
        y = F.scaled_dot_product_attention(self.rotary(q, scale=head_dim**-0.5), k, v, scale=1.0)
        return self.out(y.transpose(1, 2).reshape(B, T, C))


class FeedForward(nn.Sequential):
    def __init__(self, width: int, mult: int, dropout: float):
        super().__init__(
            nn.Linear(width, mult * width), nn.GELU(), nn.Dropout(dropout), nn.Linear(mult * width, width)
        )


class FiLM(nn.Module):
    """Feature-wise modulation by the timestep embedding: LN(h) · (1 + scale(t)) + shift(t)."""

    def __init__(self, width: int):
        super().__init__()
        self.norm = nn.LayerNorm(width)
        self.scale_shift = nn.Linear(width, 2 * width)

    def forward(self, h: torch.Tensor, t_emb: torch.Tensor) -> torch.Tensor:
        """h: (B, T, C), t_emb: (B, C) → (B, T, C)."""
        scale, shift = self.scale_shift(t_emb)[:, None, :].chunk(2, dim=-1)  # (B, 1, C) each
        return self.norm(h) * (1 + scale) + shift


class DuetBlock(nn.Module):
    """One InterGen block; the same weights serve the lead and the follow."""

    def __init__(self, width: int, heads: int, ff_mult: int, dropout: float):
        super().__init__()
        self.film_self, self.self_attn = FiLM(width), Attention(width, heads)
        self.film_audio, self.audio_attn = FiLM(width), Attention(width, heads)
        self.film_partner, self.partner_norm = FiLM(width), nn.LayerNorm(width)
        self.partner_attn = Attention(width, heads)
        self.film_ff, self.ff = FiLM(width), FeedForward(width, ff_mult, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, h, partner, audio_k, audio_v, t_emb):
        """h, partner: (B', T, C); audio_k, audio_v: (B', nh, T, hd), the music's keys and values
        (`audio_attn.keys_values`); t_emb: (B', C) → (B', T, C)."""
        x = self.film_self(h, t_emb)
        h = h + self.drop(self.self_attn(x, x))
        h = h + self.drop(self.audio_attn.attend(self.film_audio(h, t_emb), audio_k, audio_v))
        h = h + self.drop(self.partner_attn(self.film_partner(h, t_emb), self.partner_norm(partner)))
        return h + self.drop(self.ff(self.film_ff(h, t_emb)))


class AudioEncoder(nn.Module):
    """audio (B, T, A) → tokens (B, T, C): a projection and `layers` pre-LN transformer layers."""

    def __init__(self, audio_dims: int, width: int, heads: int, layers: int, ff_mult: int, dropout: float):
        super().__init__()
        self.project = nn.Linear(audio_dims, width)
        self.attn_norms = nn.ModuleList(nn.LayerNorm(width) for _ in range(layers))
        self.attns = nn.ModuleList(Attention(width, heads) for _ in range(layers))
        self.ff_norms = nn.ModuleList(nn.LayerNorm(width) for _ in range(layers))
        self.ffs = nn.ModuleList(FeedForward(width, ff_mult, dropout) for _ in range(layers))
        self.out_norm = nn.LayerNorm(width)

    def forward(self, audio: torch.Tensor) -> torch.Tensor:
        h = self.project(audio)
        for attn_norm, attn, ff_norm, ff in zip(self.attn_norms, self.attns, self.ff_norms, self.ffs):
            x = attn_norm(h)
            h = h + attn(x, x)
            h = h + ff(ff_norm(h))
        return self.out_norm(h)


def timestep_embedding(timestep: torch.Tensor, width: int) -> torch.Tensor:
    """Sinusoidal embedding of integer diffusion steps: timestep (B,) i64 → (B, width) f32."""
    half = width // 2
    freqs = torch.exp(-math.log(10_000.0) * torch.arange(half, dtype=torch.float32) / half)
    angles = timestep.to(torch.float32)[:, None] * freqs[None, :]
    return torch.cat((angles.cos(), angles.sin()), dim=-1)


class DuetDenoiser(nn.Module):
    """Predicts the clean pair motion x0 from x_t; see the module doc for the layout."""

    def __init__(self, preset: Preset, audio_dims: int):
        super().__init__()
        C = preset.latent
        self.width = C
        self.audio_dims = audio_dims
        self.motion_in = nn.Linear(DIMS_PER_DANCER, C)  # shared by both dancers
        self.role = nn.Parameter(torch.randn(2, C) * 0.02)  # (2, C): lead, follow
        self.time_mlp = nn.Sequential(nn.Linear(C, C), nn.SiLU(), nn.Linear(C, C))
        self.audio_encoder = AudioEncoder(
            audio_dims, C, preset.heads, preset.audio_layers, preset.ff_mult, preset.dropout
        )
        self.null_audio = nn.Parameter(torch.randn(C) * 0.02)  # (C,) the unconditional "music"
        self.audio_in = nn.Linear(C, C)  # audio token of frame i → added to both dancers' frame i
        self.blocks = nn.ModuleList(
            DuetBlock(C, preset.heads, preset.ff_mult, preset.dropout) for _ in range(preset.blocks)
        )
        self.out_norm = nn.LayerNorm(C)
        self.motion_out = nn.Linear(C, DIMS_PER_DANCER)
        # presets.Preset.x0_skip: the gates g(t) (C → 262 per dancer), zero at the start. Registered
        # last, so its parameters come after every other one (optimizer state indices stay valid).
        self.x0_skip = nn.Linear(C, DIMS_PER_DANCER) if preset.x0_skip else None
        if self.x0_skip is not None:
            nn.init.zeros_(self.x0_skip.weight)
            nn.init.zeros_(self.x0_skip.bias)

    def forward(self, x_t, timestep, audio, audio_mask):
        """One denoiser call as training sees it: x_t: (B, 150, 524) normalised; timestep: (B,) i64
        in 0…999; audio: (B, 150, A) normalised; audio_mask: (B,) f32, 1 = condition on the audio,
        0 = null audio. Returns x0: (B, 150, 524). The export splits it into its two halves."""
        return self.denoise(x_t, timestep, *self.encode_audio(audio, audio_mask))

    def encode_audio(self, audio, audio_mask):
        """Everything the denoiser takes from the music; none of it depends on x_t or the step.

        audio: (B, 150, A) normalised; audio_mask: (B,) f32, 1 = the audio, 0 = the null audio
        (then the result is the same for any audio). Returns
        audio_in: (B, 150, C), the encoded music added to the motion tokens frame by frame, and
        audio_kv: (B, blocks, 2, heads, 150, head_dim), every block's cross-attention keys (index
        0, rotary applied) and values (index 1)."""
        tokens = self.audio_encoder(audio)  # (B, T, C)
        keep = audio_mask.to(tokens.dtype)[:, None, None]  # (B, 1, 1)
        tokens = keep * tokens + (1 - keep) * self.null_audio  # (B, T, C)
        kv = [torch.stack(block.audio_attn.keys_values(tokens), dim=1) for block in self.blocks]  # (B, 2, nh, T, hd) each
        return self.audio_in(tokens), torch.stack(kv, dim=1)

    def denoise(self, x_t, timestep, audio_in, audio_kv):
        """x_t: (B, 150, 524) normalised; timestep: (B,) i64 in 0…999; audio_in, audio_kv: what
        `encode_audio` returned for these rows. Returns x0: (B, 150, 524)."""
        B, T, _ = x_t.shape
        t_emb = self.time_mlp(timestep_embedding(timestep, self.width)).repeat(2, 1)  # (2B, C)
        lead, follow = x_t[..., :DIMS_PER_DANCER], x_t[..., DIMS_PER_DANCER:]  # (B, T, 262) each
        h = self.motion_in(torch.cat((lead, follow), dim=0))  # (2B, T, C): [lead; follow]
        h = h + self.role.repeat_interleave(B, dim=0)[:, None, :] + audio_in.repeat(2, 1, 1)
        for i, block in enumerate(self.blocks):
            audio_k, audio_v = audio_kv[:, i, 0].repeat(2, 1, 1, 1), audio_kv[:, i, 1].repeat(2, 1, 1, 1)  # (2B, nh, T, hd)
            partner = torch.cat((h[B:], h[:B]), dim=0)  # (2B, T, C): [follow; lead]
            h = block(h, partner, audio_k, audio_v, t_emb)
        out = self.motion_out(self.out_norm(h))  # (2B, T, 262)
        if self.x0_skip is not None:
            gate = self.x0_skip(t_emb)[:, None, :]  # (2B, 1, 262): per timestep and channel
            out = out + gate * (torch.cat((lead, follow), dim=0) - out)
        return torch.cat((out[:B], out[B:]), dim=-1)  # (B, T, 524)


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


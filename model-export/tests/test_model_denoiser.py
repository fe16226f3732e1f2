"""The denoiser: shapes, the shared block's symmetry, the null audio, ONNX export parity."""

import numpy as np
import pytest
import torch

from duodance_train.export import check_onnx_against_torch, export_onnx
from duodance_train.model import DuetDenoiser, Rotary
from duodance_train.presets import PRESETS, get_preset
from duodance_train.sampler import ort_denoiser

torch.set_num_threads(1)
AUDIO_DIMS = 88


@pytest.fixture(scope="module")
def tiny():
    torch.manual_seed(0)
    return DuetDenoiser(get_preset("tiny"), AUDIO_DIMS).eval()


def inputs(batch, seed=0, audio_dims=AUDIO_DIMS):
    g = torch.Generator().manual_seed(seed)
    return (
        torch.randn(batch, 150, 524, generator=g),
        torch.randint(0, 1000, (batch,), generator=g),
        torch.randn(batch, 150, audio_dims, generator=g),
        torch.ones(batch),
    )


def swap_dancers(x):
    return torch.cat((x[..., 262:], x[..., :262]), dim=-1)


def test_output_shape_matches_input(tiny):
    with torch.no_grad():
        assert tiny(*inputs(3)).shape == (3, 150, 524)


def test_shared_block_is_swap_equivariant_without_role_embedding(tiny):
    """One block serves both dancers: swapping lead and follow swaps the outputs exactly, once the
    only role-specific parameter (the role embedding) is equal for both."""
    x_t, t, audio, mask = inputs(2)
    with torch.no_grad():
        assert not torch.allclose(tiny(x_t, t, audio, mask), swap_dancers(tiny(swap_dancers(x_t), t, audio, mask)), atol=1e-4)
        role = tiny.role.clone()
        tiny.role[:] = 0
        try:
            out, swapped = tiny(x_t, t, audio, mask), tiny(swap_dancers(x_t), t, audio, mask)
        finally:
            tiny.role[:] = role
    torch.testing.assert_close(swap_dancers(swapped), out, atol=1e-5, rtol=1e-5)


def test_partner_motion_reaches_each_dancer(tiny):
    """Mutual attention: changing only the follow changes the lead's prediction."""
    x_t, t, audio, mask = inputs(1)
    moved = x_t.clone()
    moved[..., 262:] += 1.0
    with torch.no_grad():
        lead, lead_moved = tiny(x_t, t, audio, mask)[..., :262], tiny(moved, t, audio, mask)[..., :262]
    assert (lead - lead_moved).abs().max() > 1e-3


def test_null_audio_ignores_the_audio(tiny):
    x_t, t, audio, _ = inputs(2)
    null = torch.zeros(2)
    with torch.no_grad():
        a = tiny(x_t, t, audio, null)
        b = tiny(x_t, t, torch.randn_like(audio), null)
        c = tiny(x_t, t, torch.randn_like(audio), torch.ones(2))
    torch.testing.assert_close(a, b)
    assert (a - c).abs().max() > 1e-3


def test_rows_of_a_batch_are_independent(tiny):
    """Guidance batches conditional and unconditional rows: a row's output must not depend on its
    neighbours (no batch statistics anywhere)."""
    x_t, t, audio, mask = inputs(4)
    mask[1::2] = 0
    with torch.no_grad():
        together = tiny(x_t, t, audio, mask)
        alone = torch.cat([tiny(x_t[i : i + 1], t[i : i + 1], audio[i : i + 1], mask[i : i + 1]) for i in range(4)])
    torch.testing.assert_close(together, alone, atol=1e-5, rtol=1e-5)


def test_rotary_scores_depend_only_on_frame_difference():
    rotary = Rotary(8, frames=20)
    q = torch.randn(1, 1, 1, 8).expand(1, 1, 20, 8)
    k = torch.randn(1, 1, 1, 8).expand(1, 1, 20, 8)
    scores = rotary(q)[0, 0] @ rotary(k)[0, 0].T  # (20, 20)
    torch.testing.assert_close(scores[3, 5], scores[10, 12])
    torch.testing.assert_close(scores[7, 2], scores[17, 12])


def test_rotary_turns_each_channel_pair_by_its_frame_angle():
    """The table-and-matrix form is RoFormer's pairwise rotation: channels (2i, 2i+1) of frame p
    turned by p·base^(−2i/hd), times the scale."""
    head_dim, frames = 8, 20
    x = torch.randn(2, 3, frames, head_dim)
    even, odd = x[..., 0::2], x[..., 1::2]
    angle = torch.arange(frames)[:, None] * 10_000.0 ** (-torch.arange(0, head_dim, 2) / head_dim)
    expected = torch.stack((even * angle.cos() - odd * angle.sin(), even * angle.sin() + odd * angle.cos()), dim=-1)
    torch.testing.assert_close(Rotary(head_dim, frames=frames)(x, scale=0.5), 0.5 * expected.flatten(-2))


def test_presets_are_sized_as_documented():
    tiny_params = sum(p.numel() for p in DuetDenoiser(PRESETS["tiny"], AUDIO_DIMS).parameters())
    assert tiny_params * 4 < 1_000_000  # fp32 weights under 1 MB
    for preset in PRESETS.values():
        assert preset.latent % preset.heads == 0 and (preset.latent // preset.heads) % 2 == 0


def test_null_context_is_one_context_for_every_window(tiny):
    """The sampler encodes the null audio once per request and reuses it for every window."""
    _, _, audio, _ = inputs(3)
    with torch.no_grad():
        a = tiny.encode_audio(audio, torch.zeros(3))
        b = tiny.encode_audio(torch.zeros(1, 150, AUDIO_DIMS), torch.zeros(1))
    for got, one in zip(a, b):
        torch.testing.assert_close(got, one.expand_as(got))


def test_context_layout_is_the_documented_one(tiny):
    preset = get_preset("tiny")
    with torch.no_grad():
        audio_in, audio_kv = tiny.encode_audio(torch.zeros(2, 150, AUDIO_DIMS), torch.ones(2))
    head_dim = preset.latent // preset.heads
    assert audio_in.shape == (2, 150, preset.latent)
    assert audio_kv.shape == (2, preset.blocks, 2, preset.heads, 150, head_dim)


def test_onnx_graphs_compose_to_torch_at_other_batch_sizes(tiny, tmp_path):
    context_path, denoiser_path = export_onnx(tiny, tmp_path)
    assert check_onnx_against_torch(tiny, tmp_path) < 1e-4
    assert context_path.stat().st_size + denoiser_path.stat().st_size < 1_000_000
    x_t, t, audio, mask = inputs(5, seed=3)
    mask[::2] = 0
    ort = ort_denoiser(context_path, denoiser_path, threads=1)
    got = ort.denoise(x_t.numpy(), t.numpy(), ort.encode_audio(audio.numpy(), mask.numpy()))
    with torch.no_grad():
        expected = tiny(x_t, t, audio, mask).numpy()
    assert np.abs(got - expected).max() < 1e-4


def test_the_x0_skip_starts_closed_opens_per_timestep_and_exports(tiny, tmp_path):
    import dataclasses

    skip_preset = dataclasses.replace(get_preset("tiny"), x0_skip=True)
    skipping = DuetDenoiser(skip_preset, AUDIO_DIMS).eval()
    missing, unexpected = skipping.load_state_dict(tiny.state_dict(), strict=False)
    assert not unexpected and sorted(missing) == ["x0_skip.bias", "x0_skip.weight"]
    assert [name for name, _ in skipping.named_parameters()][-2:] == ["x0_skip.weight", "x0_skip.bias"]
    x_t, t, audio, mask = inputs(2, seed=5)
    with torch.no_grad():
        assert torch.equal(skipping(x_t, t, audio, mask), tiny(x_t, t, audio, mask))  # closed: the same function
        skipping.x0_skip.bias.fill_(1.0)  # wide open at every timestep: x0 is x_t
        assert torch.allclose(skipping(x_t, t, audio, mask), x_t, atol=1e-6)
        skipping.x0_skip.bias.fill_(0.5)
        skipping.x0_skip.weight.normal_(0, 0.1)  # gates that depend on the timestep
        low, high = skipping(x_t, torch.tensor([3, 3]), audio, mask), skipping(x_t, torch.tensor([900, 900]), audio, mask)
        assert not torch.allclose(low, high)
    export_onnx(skipping, tmp_path)
    assert check_onnx_against_torch(skipping, tmp_path) < 1e-4

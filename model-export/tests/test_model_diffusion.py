"""Schedule, step times and the DDIM update (docs/contracts.md §5)."""

import math

import numpy as np
import pytest

from duodance_train.diffusion import alpha_at, cosine_alphas_cumprod, ddim_step, ddim_timesteps


def test_cosine_schedule_telescopes_to_the_closed_form():
    """Where β is not clipped, Π(1 − β) telescopes to ᾱ((t+1)/T) / ᾱ(0)."""
    a = cosine_alphas_cumprod(1000)
    f = lambda s: math.cos((s + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
    for t in (0, 10, 250, 500, 900):
        assert a[t] == pytest.approx(f((t + 1) / 1000) / f(0), rel=1e-9)
    assert a.shape == (1000,) and np.all(np.diff(a) < 0) and 0 < a[-1] < 1e-4 and a[0] > 0.9999


def test_ddim_timesteps_follow_the_integer_formula():
    assert ddim_timesteps(50)[:3] == [-1, 19, 39] and ddim_timesteps(50)[-1] == 999 and len(ddim_timesteps(50)) == 51
    assert ddim_timesteps(3) == [-1, 332, 665, 999]
    assert ddim_timesteps(1000) == list(range(-1, 1000))
    with pytest.raises(ValueError):
        ddim_timesteps(0)


def test_alpha_of_minus_one_is_one():
    a = cosine_alphas_cumprod(1000)
    assert alpha_at(a, -1) == 1.0 and alpha_at(a, 5) == a[5]


def test_deterministic_ddim_moves_along_the_same_noise():
    """With eta = 0 and an exact x0, x_t = √ᾱ_t·x0 + √(1−ᾱ_t)·ε steps to √ᾱ_n·x0 + √(1−ᾱ_n)·ε."""
    rng = np.random.default_rng(0)
    x0, eps = rng.standard_normal((2, 3, 4))
    a_t, a_n = 0.3, 0.7
    x_t = math.sqrt(a_t) * x0 + math.sqrt(1 - a_t) * eps
    np.testing.assert_allclose(ddim_step(x_t, x0, a_t, a_n, 0.0, None), math.sqrt(a_n) * x0 + math.sqrt(1 - a_n) * eps)
    np.testing.assert_array_equal(ddim_step(x_t, x0, a_t, 1.0, 0.0, None), x0)


def test_stochastic_ddim_adds_sigma_z():
    rng = np.random.default_rng(1)
    x0, x_t, z = rng.standard_normal((3, 5))
    a_t, a_n, eta = 0.2, 0.6, 0.5
    sigma = eta * math.sqrt((1 - a_t / a_n) * (1 - a_n) / (1 - a_t))
    eps = (x_t - math.sqrt(a_t) * x0) / math.sqrt(1 - a_t)
    expected = math.sqrt(a_n) * x0 + math.sqrt(1 - a_n - sigma**2) * eps + sigma * z
    np.testing.assert_allclose(ddim_step(x_t, x0, a_t, a_n, eta, z), expected)
    with pytest.raises(ValueError):
        ddim_step(x_t, x0, a_t, a_n, eta, None)
    with pytest.raises(ValueError):
        ddim_step(x_t, x0, a_t, a_n, 1.5, z)

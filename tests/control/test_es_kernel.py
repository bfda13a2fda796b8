"""The compiled single-env step (both forms) agrees with the batched torch update bit for bit."""

import math

import numpy as np
import pytest
import torch

from esdrl.control.es_kernel import es_step


def torch_step(theta, phase, shift, amplitudes, scale, dt, low, high, clip_theta, feedback):
    """What ``BoundedES._update`` computes for one engaged env (a float32 dither, torch's fused add, clamps): the
    output and θ."""
    theta, low, high = torch.from_numpy(theta), torch.from_numpy(low), torch.from_numpy(high)
    if clip_theta:
        theta = theta.clamp(low, high)
    dither = torch.cos(torch.add(torch.from_numpy(phase), torch.tensor(shift, dtype=torch.float64))).float()
    dither = dither * torch.from_numpy(amplitudes) * torch.tensor(scale)
    if feedback:
        return dither.clamp(low, high).numpy(), theta.numpy()
    stepped = torch.add(theta, dither, alpha=dt).clamp(low, high).numpy()
    return stepped, stepped


def call(theta, phases, row, shift, amplitudes, scale, low, high, clip_theta, feedback, engaged=True):
    """``es_step`` with Δt = 0.1: its output, its θ and whether it took θ as finite."""
    out, kept = np.full_like(theta, 7.0), np.full_like(theta, 7.0)
    ok = es_step(
        theta,
        phases,
        row,
        shift,
        amplitudes,
        scale,
        float(np.float32(0.1)),
        low,
        high,
        clip_theta,
        feedback,
        engaged,
        kept,
        out,
    )
    return out, (kept if feedback and clip_theta else theta if feedback else out), ok


@pytest.mark.parametrize("clip_theta", [False, True])
@pytest.mark.parametrize("feedback", [False, True])
def test_step_equals_the_batched_torch_update_bit_for_bit(clip_theta, feedback):
    rng = np.random.default_rng(0)
    n = 22
    low, high = np.full(n, -2.0, np.float32), np.full(n, 2.0, np.float32)
    amplitudes = rng.uniform(0.1, 3.0, n).astype(np.float32)
    for trial in range(300):
        theta = (rng.normal(size=(1, n)) * 1.5).astype(np.float32)  # some outside the bounds, some steps clipped
        phases = rng.uniform(0, 2 * math.pi, (64, n))
        row, shift = int(rng.integers(64)), float(rng.normal() * 20)
        scale = np.float32(rng.uniform(0.1, 3.0)) if trial % 5 else np.float32(1.0)
        out, kept, ok = call(theta, phases, row, shift, amplitudes, scale, low, high, clip_theta, feedback)
        expected = torch_step(
            theta, phases[row : row + 1], shift, amplitudes, scale, 0.1, low, high, clip_theta, feedback
        )
        assert ok and np.array_equal(out, expected[0]) and np.array_equal(kept, expected[1]), trial


def test_scale_zero_gives_no_dither_and_a_disengaged_step_keeps_theta():
    n = 5
    theta = np.array([[-0.0, 0.5, 3.0, -3.0, 1.0]], np.float32)
    bounds = np.full(n, -2.0, np.float32), np.full(n, 2.0, np.float32)
    args = (np.full((64, n), 1.0), 0, 0.3, np.ones(n, np.float32))
    held = np.float32(0.0)  # a cost that is not finite
    out, kept, _ = call(theta, *args, held, *bounds, False, False)
    assert out.tolist() == [[0.0, 0.5, 2.0, -2.0, 1.0]] and not np.signbit(out[0, 0])  # θ + (+0), then clipped
    out, kept, _ = call(theta, *args, held, *bounds, True, True)
    assert out.tolist() == [[0.0] * n] and not np.signbit(out).any()  # u = +0
    assert kept.tolist() == [[0.0, 0.5, 2.0, -2.0, 1.0]]  # the warm-started θ, clipped
    out, _, _ = call(theta, *args, np.float32(1.0), *bounds, False, False, engaged=False)
    assert np.array_equal(out, theta)  # θ as it was, not clipped (no warm start)
    out, _, _ = call(theta, *args, np.float32(1.0), *bounds, True, False, engaged=False)
    assert out.tolist() == [[0.0, 0.5, 2.0, -2.0, 1.0]]


@pytest.mark.parametrize("feedback", [False, True])
@pytest.mark.parametrize(
    "bad, clip_theta, refused",
    [(math.nan, False, True), (math.nan, True, True), (math.inf, False, True), (math.inf, True, False)],
)
def test_a_theta_that_is_not_finite_is_refused_unless_the_clip_makes_it_finite(bad, clip_theta, refused, feedback):
    # as the batched path: it checks θ after the warm start's clip, and torch.clamp(∞) is the bound
    theta = np.array([[0.0, bad, 0.0]], np.float32)
    bounds = np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32)
    _, _, ok = call(
        theta, np.zeros((1, 3)), 0, 0.0, np.ones(3, np.float32), np.float32(1.0), *bounds, clip_theta, feedback
    )
    assert ok is not refused

"""Running cost normalisation and the dither-amplitude schedules, on both backends."""

import math

import numpy as np
import pytest
import torch

from esdrl.control.es_adaptive import (
    adaptive_one,
    amplitude,
    phase_turning_point,
    running_cost,
    running_step,
    running_step_one,
    stats_cap,
)
from esdrl.control.es_backend import NumpyOps, ScalarOps, TorchOps
from esdrl.hparams import ESConfig

BACKENDS = [(TorchOps, lambda x: torch.tensor(x, dtype=torch.float64)), (NumpyOps, lambda x: np.asarray(x, np.float64))]


@pytest.mark.parametrize("ops, array", BACKENDS)
def test_running_cost_is_a_plain_mean_then_an_exponential_one(ops, array):
    cfg = ESConfig(n_params=1, cost_norm="running", cost_rate=0.5, cost_scale_min=1e-3)
    stats = array([[0.0, 0.0, 0.0]])
    y, stats = running_cost(ops, array([[4.0]]), stats, cfg)
    assert float(y[0, 0]) == 0.0 and [float(v) for v in stats[0]] == [1.0, 4.0, 0.0]  # the first sample is its mean
    y, stats = running_cost(ops, array([[8.0]]), stats, cfg)  # rate 1/2: mean 6, dev (0 + 2)/2 = 1
    assert [float(v) for v in stats[0]] == [2.0, 6.0, 1.0] and float(y[0, 0]) == pytest.approx(2.0)
    y, stats = running_cost(ops, array([[6.0]]), stats, cfg)  # count saturates at 1/rate = 2: rate stays 1/2
    assert [float(v) for v in stats[0]] == [2.0, 6.0, 0.5] and float(y[0, 0]) == 0.0
    assert stats_cap(0.01) == 100.0


@pytest.mark.parametrize("ops, array", BACKENDS)
def test_running_cost_keeps_its_statistics_where_the_cost_is_not_finite(ops, array):
    cfg = ESConfig(n_params=1, cost_norm="running")
    stats = array([[3.0, 1.0, 0.5], [3.0, 1.0, 0.5]])
    ok = array([[1.0], [0.0]]) > 0.5
    _, new = running_cost(ops, array([[2.0], [0.0]]), stats, cfg, ok)
    assert [float(v) for v in new[1]] == [3.0, 1.0, 0.5] and float(new[0, 0]) == 4.0


@pytest.mark.parametrize("ops, array", BACKENDS)
def test_adaptive_amplitude_is_cernmls_sigmoid_of_the_averaged_cost(ops, array):
    cfg = ESConfig(
        n_params=1,
        amplitude="adaptive",
        amp_target=1.0,
        amp_min=0.2,
        amp_max=3.0,
        amp_midpoint=0.3,
        amp_sensitivity=7.0,
        amp_rate=0.5,
    )
    fresh = array([[1.0]]) > 0.5
    amp, avg = amplitude(ops, array([[0.4]]), array([[0.0]]), array([[0.0]]), fresh, cfg)
    expected = 0.2 + 2.8 / (1 + math.exp(-7.0 * (0.6 - 0.3)))
    assert float(avg[0, 0]) == 0.4 and float(amp[0, 0]) == pytest.approx(expected, rel=1e-6)
    amp, avg = amplitude(ops, array([[1.0]]), amp, avg, ~fresh, cfg)  # averaged: c̄ = 0.4 + 0.5 (1 − 0.4) = 0.7
    assert float(avg[0, 0]) == pytest.approx(0.7)
    assert float(amp[0, 0]) == pytest.approx(0.2 + 2.8 / (1 + math.exp(-7.0 * (0.3 - 0.3))), rel=1e-6)


@pytest.mark.parametrize("ops, array", BACKENDS)
def test_decay_is_geometric_with_a_floor(ops, array):
    cfg = ESConfig(n_params=1, amplitude="decay", amp_max=1.0, amp_min=0.3, amp_decay=0.5)
    amp = array([[0.0]]).astype("float32") if ops is NumpyOps else torch.zeros(1, 1)
    seen = []
    for i in range(4):
        flag = array([[float(i == 0)]]) > 0.5
        amp, avg = amplitude(ops, array([[0.0]]), amp, None, flag, cfg)
        seen.append(float(amp[0, 0]))
    assert avg is None and seen == pytest.approx([1.0, 0.5, 0.3, 0.3])


@pytest.mark.parametrize("amp_min, amp_max, sensitivity", [(0.1, 1.0, 7.0), (0.1, 0.7, 40.0), (0.3, 1.3, 300.0)])
def test_the_single_env_formulas_give_the_bits_of_the_generic_ones(amp_min, amp_max, sensitivity):
    """``running_step_one`` and ``adaptive_one`` (the lean path's Python-float versions) against ``running_step``
    and ``amplitude`` with ``ScalarOps``, over costs that reach both ends of the amplitude range."""
    cfg = ESConfig(
        n_params=1,
        cost_norm="running",
        cost_rate=0.05,
        amplitude="adaptive",
        amp_target=0.4,
        amp_min=amp_min,
        amp_max=amp_max,
        amp_sensitivity=sensitivity,
        amp_rate=0.3,
    )
    rng = np.random.default_rng(0)
    hits = set()
    for _ in range(3000):
        cost = float(rng.standard_normal() * 10.0 ** rng.integers(-3, 3))
        count, mean, dev = float(rng.integers(0, 25)), float(rng.standard_normal()), float(abs(rng.standard_normal()))
        dev = 0.0 if rng.random() < 0.1 else dev
        generic = running_step(ScalarOps, cost, count, mean, dev, cfg)
        assert [np.float64(v).tobytes() for v in running_step_one(cost, count, mean, dev, cfg)] == [
            np.float64(v).tobytes() for v in generic
        ]
        amp, avg = np.float32(rng.uniform(amp_min, amp_max)), float(rng.standard_normal())
        for fresh in (False, True):
            for ok in (True, False):
                want = amplitude(ScalarOps, cost, amp, avg, fresh, cfg, ok)
                got = adaptive_one(cost, amp, avg, fresh, cfg, ok)
                assert type(got[0]) is type(want[0]) is np.float32 and got[0].tobytes() == want[0].tobytes()
                assert np.float64(got[1]).tobytes() == np.float64(want[1]).tobytes()
                hits.add(float(got[0]) in (float(np.float32(amp_min)), float(np.float32(amp_max))))
    assert hits == {True, False}


SCHEDULED = dict(n_params=3, amplitude="adaptive", amp_target=1.0, amp_min=0.25, amp_max=4.0, amp_gain=0.5)


def _phase_slope(cfg: ESConfig, cost: float, h: float = 1e-6) -> float:
    """d/dc of y·A(c)^p by central differences, A of the cost itself (c̄ = c, amp_rate 1)."""

    def phase(c):
        amp = cfg.amp_min + (cfg.amp_max - cfg.amp_min) / (
            1 + math.exp(-cfg.amp_sensitivity * (abs(c - cfg.amp_target) - cfg.amp_midpoint))
        )
        return (c - cfg.cost_offset) / cfg.cost_scale * amp**cfg.amp_gain

    return (phase(cost + h) - phase(cost - h)) / (2 * h)


@pytest.mark.parametrize("gain, expected", [(0.5, 0.683), (1.0, 0.563)])
def test_the_scheduled_phase_turns_where_its_slope_in_the_cost_is_zero(gain, expected):
    cfg = ESConfig(**{**SCHEDULED, "amp_gain": gain})
    turn = phase_turning_point(cfg)
    assert turn == pytest.approx(expected, abs=1e-3)
    assert _phase_slope(cfg, turn - 0.01) > 0 > _phase_slope(cfg, turn + 0.01)  # rising below it, falling above


def test_minimising_a_cost_below_its_offset_turns_on_the_other_side():
    cfg = ESConfig(**{**SCHEDULED, "maximize": False, "amp_target": -1.0})  # the mirror image of the maximiser
    assert phase_turning_point(cfg) == pytest.approx(-0.683, abs=1e-3)


@pytest.mark.parametrize(
    "change",
    [
        {"cost_offset": 1.0},  # y measured from the target: the slope stays positive whatever the range
        {"amp_min": 0.5, "amp_max": 2.0},  # a narrower range: A falls too gently to turn the phase
        {"amp_gain": 0.0},
        {"cost_norm": "running"},
        {"amplitude": "decay"},  # no schedule driven by the cost
    ],
)
def test_no_turning_point_where_the_phase_rises_to_the_target(change):
    cfg = ESConfig(**{**SCHEDULED, **change})
    assert phase_turning_point(cfg) is None
    if change == {"cost_offset": 1.0}:
        assert all(_phase_slope(cfg, c) > 0 for c in np.linspace(-2.0, 0.999, 200))

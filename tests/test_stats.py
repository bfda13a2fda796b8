import math

import pytest
import torch

from esdrl.stats import ci_summary, mean_ci, paired_mean_ci, t_975


def test_t_interval_on_known_data():
    # n = 4, mean 2.5, s = sqrt(5/3); t_0.975(3) = 3.182446
    n, mean, half = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert (n, mean) == (4, 2.5)
    assert half == pytest.approx(3.182446 * math.sqrt(5 / 3) / 2, rel=1e-6)
    assert t_975(1000) == pytest.approx(1.962339, rel=1e-5)


def test_nan_values_are_left_out_and_undefined_statistics_say_why():
    assert ci_summary(torch.tensor([1.0, float("nan"), 3.0]))["n"] == 2
    assert ci_summary([float("nan")]) == {"mean": None, "ci95": None, "n": 0, "why": "no finite value"}
    one = ci_summary([2.0])
    assert one["mean"] == 2.0 and one["ci95"] is None and "one finite value" in one["why"]


def test_paired_interval_is_over_the_differences_of_pairs_where_both_are_finite():
    a, b = [3.0, 5.0, math.nan, 9.0, 1.0], [1.0, 2.0, 4.0, math.inf, 0.0]
    assert paired_mean_ci(a, b) == mean_ci([2.0, 3.0, 1.0])  # the NaN and the inf pair drop out


@pytest.mark.parametrize(
    "mean, half, kwargs, text",
    [
        (0.775, 0.025, {}, "0.775 ± 0.025"),  # a half-width starting with 1 or 2 keeps two digits
        (0.0613, 0.019, {}, "0.061 ± 0.019"),
        (13.28, 1.361, {}, "13.3 ± 1.4"),
        (0.042, 0.00512, {"unit": " m"}, "0.042 ± 0.005 m"),  # otherwise one
        (0.999, 1.17e-11, {}, "0.999 ± < 0.001"),  # below the mean's third significant digit
        (2.63e-41, 5.3e-42, {}, "(2.6 ± 0.5)e-41"),  # a common exponent far from 1
        (-0.0003, 0.019, {"signed": True}, "-0.000 ± 0.019"),  # a difference near 0 with a wide interval stays fixed
        (0.233, 0.051, {"signed": True}, "+0.23 ± 0.05"),
        (0.5, None, {}, "0.5"),
        (None, None, {}, "—"),
    ],
)
def test_an_interval_is_shown_with_the_digits_it_supports(mean, half, kwargs, text):
    from esdrl.stats import format_interval

    assert format_interval(mean, half, **kwargs) == text


def test_the_t_quantile_is_scipy_stats_own_bit_for_bit():
    from scipy.stats import t

    assert all(t_975(dof) == float(t.ppf(0.975, dof)) for dof in (1, 2, 3, 4, 9, 19, 49, 199, 1999))

import math

import pytest
import torch
from hypothesis import example, given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

from esdrl import keys
from esdrl.control.es import BoundedES, ESConfig, NonFiniteCostError, dither_ratios
from esdrl.plants.scalar import ScalarTVEnv


def es_state(n_env, n, cost, theta=None, step=0, engaged=False):
    return TensorDict(
        {
            keys.OBJECTIVE: torch.as_tensor(cost, dtype=torch.float32).reshape(n_env, 1),
            keys.ES_THETA: torch.zeros(n_env, n) if theta is None else theta,
            keys.ES_STEP: torch.full((n_env, 1), step, dtype=torch.int64),
            keys.ES_ENGAGED: torch.full((n_env, 1), engaged),
        },
        batch_size=[n_env],
    )


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 30),
    alpha=st.floats(1e-3, 1e3),
    omega=st.floats(1e-2, 1e4),
    k=st.floats(1e-3, 1e3),
    dt=st.floats(1e-5, 1.0),
    cost_scale=st.floats(1e-9, 1e9),
    seed=st.integers(0, 2**31 - 1),
)
@example(n=20, alpha=1.0, omega=0.0625, k=1.0, dt=1e-5, cost_scale=1.0, seed=0)  # a float32 rounding case CI found
def test_updates_bounded_for_any_cost(n, alpha, omega, k, dt, cost_scale, seed):
    gen = torch.Generator().manual_seed(seed)
    n_env = 16
    costs = torch.randn(n_env, generator=gen, dtype=torch.float64) * cost_scale
    theta = torch.randn(n_env, n, generator=gen) * 10
    step = int(torch.randint(0, 10**9, (1,), generator=gen))
    for form in ("parameter", "feedback"):
        es = BoundedES(ESConfig(n_params=n, alpha=alpha, omega=omega, k=k, dt=dt, form=form))
        td = es(es_state(n_env, n, costs, theta.clone(), step, engaged=True))
        bound = es.max_step * (1 + 1e-5) + 1e-6
        if form == "parameter":
            # θ is float32: θ + Δ rounds to θ's grid, so allow one ulp of θ on top (seen: |θ| ≈ 30, Δ ≈ 3e-6)
            ulp = torch.finfo(torch.float32).eps * theta.abs().clamp_min(1.0)
            assert ((td[keys.ES_THETA] - theta).abs() <= bound + ulp).all()
            assert torch.equal(td[keys.ACTION_ES], td[keys.ES_THETA])
        else:
            assert (td[keys.ACTION_ES].abs() <= bound).all()
        assert torch.allclose(es.max_step, torch.sqrt(alpha * es.omegas).float() * (dt if form == "parameter" else 1.0))


def test_parameter_form_matches_paper_equation():
    cfg = ESConfig(n_params=3, alpha=0.5, omega=2.0, k=15.0, dt=0.1, form="parameter", maximize=True)
    es = BoundedES(cfg)
    theta = torch.tensor([[1.0, -2.0, 0.5]])
    step, v = 7, 0.3
    td = es(es_state(1, 3, v, theta.clone(), step, engaged=True))
    w = 2.0 * dither_ratios(3).double()
    expected = theta.double() + 0.1 * torch.sqrt(0.5 * w) * torch.cos(w * step * 0.1 - 15.0 * v)
    assert torch.allclose(td[keys.ES_THETA].double(), expected, atol=1e-6)
    assert td[keys.ES_STEP].item() == step + 1


def test_feedback_form_matches_paper_equation_and_minimise_flips_sign():
    for maximize, sign in ((True, -1.0), (False, 1.0)):
        es = BoundedES(ESConfig(n_params=1, alpha=1.0, omega=400.0, k=5.0, dt=1e-3, maximize=maximize))
        td = es(es_state(1, 1, 0.8, step=123))
        expected = math.sqrt(400.0) * math.cos(400.0 * 0.123 + sign * 5.0 * 0.8)
        assert td[keys.ACTION_ES].item() == pytest.approx(expected, abs=1e-4)


def test_distinct_frequencies():
    for spread in ("linear", "sqrt"):
        r = dither_ratios(22, spread)
        assert len(set(r.tolist())) == 22 and r.min() >= 1.0 and r.max() <= 1.75 + 1e-12
    es = BoundedES(ESConfig(n_params=22))
    assert len(set(es.omegas.tolist())) == 22
    with pytest.raises(ValueError, match="ratios"):
        ESConfig(n_params=2, ratios=[1.0, 1.0])


def test_warm_start_on_engagement_only():
    es = BoundedES(ESConfig(n_params=2, dt=1e-3, form="parameter"), init_key=keys.ACTION_RL)
    td = es_state(2, 2, [0.1, 0.1])
    td.set(keys.ACTION_RL, torch.tensor([[3.0, 4.0], [5.0, 6.0]]))
    td.set(keys.BETA, torch.tensor([[0.0], [1.0]]))  # env 0 engages now, env 1 stays with RL
    out = es(td)
    assert (out[keys.ES_THETA][0] - torch.tensor([3.0, 4.0])).abs().max() <= es.max_step.max() + 1e-6
    assert torch.equal(out[keys.ES_THETA][1], torch.zeros(2))  # not engaged: θ not updated
    assert out[keys.ES_ENGAGED].squeeze(-1).tolist() == [True, False]
    # next step: already engaged, the RL action no longer overrides θ
    theta0 = out[keys.ES_THETA].clone()
    out.set(keys.ACTION_RL, torch.full((2, 2), 100.0))
    out = es(out)
    assert (out[keys.ES_THETA][0] - theta0[0]).abs().max() <= es.max_step.max() + 1e-6


def test_bounds_clip_theta():
    es = BoundedES(ESConfig(n_params=2, dt=1.0, alpha=10.0, form="parameter", low=[-1.0, 0.0], high=[1.0, 0.5]))
    td = es(es_state(4, 2, torch.randn(4), torch.zeros(4, 2), engaged=True))
    assert (td[keys.ES_THETA][:, 0].abs() <= 1.0).all() and (td[keys.ES_THETA][:, 1] >= 0).all()
    assert (td[keys.ES_THETA][:, 1] <= 0.5).all()


def test_climbs_a_static_concave_objective():
    target = torch.tensor([0.8, -0.5, 0.3])
    es = BoundedES(ESConfig(n_params=3, alpha=0.05, omega=50.0, k=2.0, dt=0.02, form="parameter"))
    td = es_state(1, 3, 0.0, engaged=True)
    start = -((td[keys.ES_THETA] - target) ** 2).sum()
    for _ in range(4000):
        td.set(keys.OBJECTIVE, -((td[keys.ES_THETA] - target) ** 2).sum(-1, keepdim=True))
        td = es(td)
    final = -((td[keys.ES_THETA] - target) ** 2).sum()
    assert final > 0.05 * start  # within ~20 % of the distance
    assert torch.allclose(td[keys.ES_THETA][0], target, atol=0.15)


def test_nonfinite_cost_raises_or_holds():
    es = BoundedES(ESConfig(n_params=2, form="parameter"))
    with pytest.raises(NonFiniteCostError, match=r"envs \[1\]"):
        es(es_state(2, 2, [0.1, math.nan], engaged=True))
    hold = BoundedES(ESConfig(n_params=2, form="parameter", on_nonfinite="hold"))
    theta = torch.ones(2, 2)
    out = hold(es_state(2, 2, [0.1, math.inf], theta.clone(), engaged=True))
    assert torch.equal(out[keys.ES_THETA][1], theta[1]) and not torch.equal(out[keys.ES_THETA][0], theta[0])
    assert out["es", "cost_ok"].squeeze(-1).tolist() == [True, False]
    assert torch.isfinite(out[keys.ACTION_ES]).all()


def test_state_primed_on_reset_and_survives_partial_reset():
    from esdrl.control import AlwaysES, HybridPolicy

    es = BoundedES(ESConfig(n_params=1, dt=1e-3))
    policy = HybridPolicy(AlwaysES(), es)
    env = TransformedEnv(ScalarTVEnv(batch_size=2, seed=0, max_steps=None), policy.make_primer())
    td = env.rollout(5, policy)
    assert td[keys.ES_STEP][:, 0].squeeze(-1).tolist() == [1, 1]  # the policy advanced the primed clock
    assert td["next", *keys.ES_STEP][:, -1].squeeze(-1).tolist() == [5, 5]  # and the env carried it
    last = td[:, -1]["next"].clone()
    last.set("_reset", torch.tensor([[True], [False]]))
    out = env.reset(last)
    assert out[keys.ES_STEP].squeeze(-1).tolist() == [0, 5]


@pytest.mark.parametrize(
    "kwargs, field",
    [({"alpha": 0.0}, "alpha"), ({"omega": -1.0}, "omega"), ({"form": "both"}, "form"), ({"dt": math.nan}, "dt"),
     ({"on_nonfinite": "ignore"}, "on_nonfinite"), ({"n_params": 0}, "n_params")],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ESConfig(**{"n_params": 2, **kwargs})


@pytest.mark.parametrize("field", ["low", "high"])
def test_a_bound_of_the_wrong_shape_names_its_field(field):
    with pytest.raises(ValueError, match=rf"{field} of shape \(3,\) is invalid"):
        BoundedES(ESConfig(n_params=2, **{field: [0.0, 1.0, 2.0]}))


def test_track_key_follows_the_setting_in_force():
    es = BoundedES(ESConfig(n_params=2, dt=0.1, form="parameter"), track_key=("plant", "applied"))
    td = es_state(1, 2, 0.3, theta=torch.full((1, 2), 9.0), engaged=True)
    td.set(("plant", "applied"), torch.tensor([[1.0, 2.0]]))  # the plant rejected θ = 9 and kept (1, 2)
    out = es(td)
    assert (out[keys.ES_THETA] - torch.tensor([[1.0, 2.0]])).abs().max() <= es.max_step.max() + 1e-6

import math
import warnings

import pytest
import torch
from hypothesis import example, given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

from esdrl import keys
from esdrl.control.es import ES_COST_OK, BoundedES, ESConfig, NonFiniteCostError, NonFiniteStateError, dither_ratios
from esdrl.control.es_backend import TorchIO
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
    [
        ({"alpha": 0.0}, "alpha"),
        ({"omega": -1.0}, "omega"),
        ({"form": "both"}, "form"),
        ({"dt": math.nan}, "dt"),
        ({"on_nonfinite": "ignore"}, "on_nonfinite"),
        ({"n_params": 0}, "n_params"),
    ],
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


# --- options beyond the paper's rule, validation, the lean batch-1 path -----------------------------------------

OPTIONS = [
    {},
    {"amplitude": "adaptive", "amp_target": 1.0, "amp_rate": 0.2, "amp_max": 3.0},
    {"amplitude": "decay", "amp_decay": 0.9, "amp_min": 0.2},
    {"cost_norm": "running", "cost_rate": 0.1, "normalize": True, "alpha_scale": [1.0, 2.0, 0.5]},
    {"amplitude": "adaptive", "amp_target": 1.0, "amp_rate": 0.3, "amp_max": 2.0, "amp_min": 0.5, "amp_gain": 0.5},
    {"amplitude": "decay", "amp_decay": 0.95, "amp_min": 0.3, "amp_max": 2.0, "amp_gain": 1.0},
]


def primed(es, n_env, cost=0.0, theta=None, step=0, engaged=False):
    td = es_state(n_env, int(es.config.n_params), torch.full((n_env,), float(cost)), theta, step, engaged)
    for key, spec in es.primer_specs().items():
        if key not in td.keys(True):
            td.set(key, spec.zero((n_env,)))
    return td


def run(es, td, costs):
    for cost in costs:
        td.set(keys.OBJECTIVE, cost.reshape(-1, 1).float())
        td = es(td)
    return td


@pytest.mark.parametrize("options", OPTIONS)
@pytest.mark.parametrize("form, dt", [("parameter", 0.1), ("parameter", 1.0), ("feedback", 0.1)])
def test_lean_single_env_path_equals_the_batched_path_bit_for_bit(options, form, dt):
    # k = 15 (not a power of 2: torch's fused add rounds k·y once, a plain a + k·y twice) and 22 parameters over
    # 200 steps (numpy's cos differs from torch's in ~0.4 % of values): the lean path must use torch's numerics
    n = 22
    options = {**options, "alpha_scale": [1.0 + i / n for i in range(n)]} if "alpha_scale" in options else options
    es = BoundedES(ESConfig(n_params=n, form=form, dt=dt, omega=3.0, k=15.0, low=-2.0, high=2.0, **options))
    costs = torch.rand(200, 4, generator=torch.Generator().manual_seed(1))
    batched = run(es, primed(es, 4, engaged=True), costs)
    singles = [run(es, primed(es, 1, engaged=True), costs[:, i]) for i in range(4)]
    for key in es.out_keys:
        assert torch.equal(torch.cat([s[key] for s in singles]), batched[key]), key


@pytest.mark.parametrize("options", OPTIONS)
def test_lean_path_equals_the_batched_path_through_engagements_warm_starts_and_held_costs(options):
    n = 5
    options = {**options, "alpha_scale": [1.0, 2.0, 0.5, 1.5, 3.0]} if "alpha_scale" in options else options
    es = BoundedES(
        ESConfig(
            n_params=n, form="parameter", dt=0.1, omega=3.0, k=15.0, low=-2.0, high=2.0, on_nonfinite="hold", **options
        ),
        init_key=keys.ACTION_RL,
    )
    gen = torch.Generator().manual_seed(3)
    costs = torch.rand(60, 4, generator=gen)
    costs[7, 1] = costs[30, 2] = math.nan  # held: θ kept, the option state kept
    betas = (torch.rand(60, 4, generator=gen) < 0.3).float()  # RL (β = 1) now and then: re-engagements
    warm = torch.randn(60, 4, n, generator=gen)

    def drive(td, columns):
        for t in range(60):
            td.set(keys.BETA, betas[t, columns].reshape(-1, 1))
            td.set(keys.ACTION_RL, warm[t, columns])
            td = run(es, td, [costs[t, columns]])
        return td

    batched = drive(primed(es, 4), slice(None))
    singles = [drive(primed(es, 1), slice(i, i + 1)) for i in range(4)]
    for key in es.out_keys + [("es", "cost_ok")]:
        assert torch.equal(torch.cat([s[key] for s in singles]), batched[key]), key


@pytest.mark.parametrize("options", OPTIONS[1:])
def test_option_state_resumes_exactly(options):
    cfg = ESConfig(n_params=3, form="parameter", dt=0.1, omega=3.0, k=4.0, low=-2.0, high=2.0, **options)
    costs = torch.rand(40, 2, generator=torch.Generator().manual_seed(2))
    es = BoundedES(cfg)
    straight = run(es, primed(es, 2, engaged=True), costs)
    half = run(es, primed(es, 2, engaged=True), costs[:20])
    saved = half.clone()  # what a checkpoint holds; a fresh module continues from it
    resumed = run(BoundedES(cfg), saved, costs[20:])
    for key in es.out_keys:
        assert torch.equal(resumed[key], straight[key]), key
    assert set(es.primer_specs()) - {keys.ES_THETA, keys.ES_STEP, keys.ES_ENGAGED}  # the option has state


@settings(max_examples=30, deadline=None)
@given(
    scale=st.floats(1e-6, 1e9),
    seed=st.integers(0, 2**31 - 1),
    mode=st.sampled_from(["adaptive", "decay"]),
    gain=st.sampled_from([0.0, 0.5, 1.0]),
)
def test_amplitude_schedules_keep_every_update_bounded(scale, seed, mode, gain):
    gen = torch.Generator().manual_seed(seed)
    cfg = ESConfig(
        n_params=5,
        form="parameter",
        dt=0.5,
        alpha=0.3,
        omega=2.0,
        k=3.0,
        amplitude=mode,
        amp_max=2.5,
        cost_norm="running",
        alpha_scale=[1.0, 2.0, 3.0, 4.0, 5.0],
        amp_gain=gain,
    )
    es = BoundedES(cfg)
    td = primed(es, 8, engaged=True)
    bound = es.max_step * (1 + 1e-5) + 1e-6
    for _ in range(20):
        before = td[keys.ES_THETA].clone()
        td = run(es, td, [torch.randn(8, generator=gen, dtype=torch.float64) * scale])
        assert ((td[keys.ES_THETA] - before).abs() <= bound).all()
        assert ((td["es", "amplitude"] >= cfg.amp_min - 1e-6) & (td["es", "amplitude"] <= cfg.amp_max + 1e-6)).all()
    assert torch.allclose(
        es.max_step, 0.5 * 2.5 * torch.sqrt(0.3 * torch.tensor([1.0, 2, 3, 4, 5]) * es.omegas).float()
    )


def test_normalize_and_alpha_scale_set_per_parameter_steps():
    cfg = ESConfig(
        n_params=2,
        form="parameter",
        dt=0.1,
        alpha=0.5,
        omega=2.0,
        low=[0.0, -10.0],
        high=[1.0, 10.0],
        normalize=True,
        alpha_scale=[1.0, 4.0],
    )
    es = BoundedES(cfg)
    expected = (
        0.1 * torch.sqrt(0.5 * torch.tensor([1.0, 4.0], dtype=torch.float64) * es.omegas) * torch.tensor([0.5, 10.0])
    )
    assert torch.allclose(es.max_step.double(), expected, rtol=1e-6)
    with pytest.raises(ValueError, match="normalize=True .* is invalid; allowed: finite low and high"):
        BoundedES(ESConfig(n_params=2, normalize=True, low=0.0))


@pytest.mark.parametrize("n", [1, 4, 22])
def test_alpha_total_splits_the_dither_power_over_the_parameters(n):
    common = dict(n_params=n, form="parameter", dt=0.5, omega=2.0, alpha_scale=[1.0 + i for i in range(n)])
    total = BoundedES(ESConfig(alpha=0.3 * n, alpha_total=True, **common))
    each = BoundedES(ESConfig(alpha=0.3, **common))
    assert torch.allclose(total.max_step, each.max_step, rtol=1e-6)
    assert torch.allclose(
        total.max_step**2 / total.omegas.float() / 0.25, 0.3 * torch.tensor(common["alpha_scale"]), rtol=1e-5
    )  # α_i = α·alpha_scale[i]/n


def test_adaptive_amplitude_is_large_far_from_the_target_and_small_near_it():
    es = BoundedES(
        ESConfig(
            n_params=2,
            form="parameter",
            amplitude="adaptive",
            amp_target=1.0,
            amp_min=0.1,
            amp_max=4.0,
            amp_midpoint=0.3,
            amp_sensitivity=7.0,
        )
    )
    far = es(primed(es, 1, cost=0.0, engaged=True))["es", "amplitude"].item()
    near = es(primed(es, 1, cost=1.0, engaged=True))["es", "amplitude"].item()
    sigmoid = lambda e: 0.1 + 3.9 / (1 + math.exp(-7.0 * (e - 0.3)))  # noqa: E731  (cernml's AdaptiveAmplitude)
    assert far == pytest.approx(sigmoid(1.0), rel=1e-6) and near == pytest.approx(sigmoid(0.0), rel=1e-6)


@pytest.mark.parametrize("gain, amp", [(1.0, 2.0), (0.5, 4.0)])
@pytest.mark.parametrize("lean", [True, False])
def test_gain_schedule_multiplies_the_phase_gain_by_a_power_of_the_amplitude(gain, amp, lean):
    # A held at amp (amp_min = amp_max): k·A^p = 2k, which an unscheduled ES with gain 2k and the same A must
    # match bit for bit (scaling by 2 is exact)
    n_env = 1 if lean else 3
    common = dict(n_params=4, form="parameter", dt=0.1, omega=3.0, amplitude="decay", amp_min=amp, amp_max=amp)
    scheduled = BoundedES(ESConfig(k=5.0, amp_gain=gain, **common))
    doubled = BoundedES(ESConfig(k=10.0, **common))
    costs = torch.rand(30, n_env, generator=torch.Generator().manual_seed(3))
    a, b = (run(es, primed(es, n_env, engaged=True), costs) for es in (scheduled, doubled))
    assert torch.equal(a[keys.ES_THETA], b[keys.ES_THETA])
    plain = run(BoundedES(ESConfig(k=5.0, **common)), primed(scheduled, n_env, engaged=True), costs)
    assert not torch.equal(a[keys.ES_THETA], plain[keys.ES_THETA])  # the schedule did change the phase


def test_decay_restarts_from_amp_max_when_es_engages_again():
    es = BoundedES(
        ESConfig(n_params=1, form="parameter", amplitude="decay", amp_decay=0.5, amp_min=0.2, amp_max=2.0),
        init_key=keys.ACTION_RL,
    )
    td = primed(es, 1, engaged=False)
    td.set(keys.ACTION_RL, torch.zeros(1, 1))
    td.set(keys.BETA, torch.zeros(1, 1))
    seen = []
    for beta in (0, 0, 0, 0, 0, 1, 0):
        td.set(keys.BETA, torch.full((1, 1), float(beta)))
        td = es(td)
        seen.append(td["es", "amplitude"].item())
    assert seen == pytest.approx([2.0, 1.0, 0.5, 0.25, 0.2, 0.2, 2.0])


@pytest.mark.parametrize("lean", [True, False])
def test_nonfinite_theta_names_its_source(lean):
    n_env = 1 if lean else 3
    es = BoundedES(ESConfig(n_params=2, form="parameter"))
    theta = torch.zeros(n_env, 2)
    theta[-1, 1] = math.nan
    with pytest.raises(NonFiniteStateError, match=rf"\('es', 'theta'\) is not finite for envs \[{n_env - 1}\]"):
        es(primed(es, n_env, theta=theta, engaged=True))
    tracked = BoundedES(ESConfig(n_params=2, form="parameter"), track_key=("plant", "applied"))
    td = primed(tracked, n_env, engaged=True)
    td.set(("plant", "applied"), theta)
    with pytest.raises(NonFiniteStateError, match=r"\('plant', 'applied'\) is not finite"):
        tracked(td)
    warm = BoundedES(ESConfig(n_params=2, form="parameter"), init_key=keys.ACTION_RL)
    td = primed(warm, n_env)
    td.set(keys.ACTION_RL, theta)
    td.set(keys.BETA, torch.zeros(n_env, 1))  # every env engages now: the NaN warm start would be used
    with pytest.raises(NonFiniteStateError, match="'action_rl' is not finite"):
        warm(td)
    td = primed(warm, n_env)
    td.set(keys.ACTION_RL, theta)
    td.set(keys.BETA, torch.ones(n_env, 1))  # nobody engages: the RL action is not ES's to check
    assert torch.isfinite(warm(td)[keys.ES_THETA]).all()


def test_a_cost_of_the_wrong_shape_is_an_error():
    es = BoundedES(ESConfig(n_params=3, form="parameter"))
    td = primed(es, 3, engaged=True)
    td.set(keys.OBJECTIVE, torch.rand(3))  # (n_env,) with n_env == n_params: was spread across parameters
    with pytest.raises(ValueError, match=r"cost \('diag', 'objective'\) of shape \(3,\) is invalid; allowed: \(3, 1\)"):
        es(td)


def test_adaptive_state_primed_and_reset_with_the_env():
    from esdrl.control import AlwaysES, HybridPolicy

    es = BoundedES(ESConfig(n_params=1, dt=1e-3, amplitude="adaptive", amp_target=1.0, cost_norm="running"))
    policy = HybridPolicy(AlwaysES(), es)
    env = TransformedEnv(ScalarTVEnv(batch_size=2, seed=0, max_steps=None), policy.make_primer())
    td = env.rollout(5, policy)
    last = td[:, -1]["next"].clone()
    assert (last["es", "amplitude"] > 0).all() and (last["es", "cost_stats"][:, 0] == 5).all()
    last.set("_reset", torch.tensor([[True], [False]]))
    out = env.reset(last)
    assert out["es", "amplitude"].squeeze(-1)[0] == 0 and out["es", "cost_stats"][0, 0] == 0  # fresh again
    assert out["es", "cost_stats"][1, 0] == 5


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"amplitude": "sigmoid"}, "amplitude"),
        ({"cost_norm": "ema"}, "cost_norm"),
        ({"amp_decay": 1.5}, "amp_decay"),
        ({"amp_min": 2.0, "amp_max": 1.0}, "amp_max"),
        ({"alpha_scale": [1.0]}, "alpha_scale"),
        ({"cost_rate": 0.0}, "cost_rate"),
        ({"amp_target": math.nan}, "amp_target"),
        ({"amplitude": "adaptive", "amp_gain": 0.7}, "amp_gain"),
        ({"amp_gain": 1.0}, "amp_gain"),
    ],
)
def test_bad_option_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"{field}=.* is invalid; allowed"):
        ESConfig(**{"n_params": 2, **kwargs})


def general_path(es, td):
    """The batched torch update, which a single CPU env would otherwise not take."""
    return es._update(td, TorchIO, es._buffers)


@pytest.mark.parametrize(
    "options", OPTIONS + [{"amplitude": "adaptive", "amp_target": 0.5, "cost_norm": "running", "normalize": True}]
)
@pytest.mark.parametrize("form", ["parameter", "feedback"])
def test_lean_path_equals_the_general_path_on_the_same_env_over_many_calls(options, form):
    # the same single-env tensordict through both updates, step by step: every output and every state leaf
    # (θ, clock, engagement, amplitude, cost statistics, cost flag), with bounds that bind, held non-finite costs,
    # re-engagements and warm starts outside the bounds
    n = 22
    options = {**options, "alpha_scale": [1.0 + i / n for i in range(n)]} if "alpha_scale" in options else options
    es = BoundedES(
        ESConfig(n_params=n, form=form, dt=0.1, omega=3.0, k=15.0, low=-0.5, high=0.5, on_nonfinite="hold", **options),
        init_key=keys.ACTION_RL,
    )
    gen = torch.Generator().manual_seed(5)
    lean, general = primed(es, 1), primed(es, 1)
    for t in range(400):
        cost = torch.rand(1, 1, generator=gen) * 4 - 1
        if t % 37 == 11:
            cost[:] = math.nan if t % 2 else -math.inf
        beta = (torch.rand(1, 1, generator=gen) < 0.1).float()
        warm = torch.randn(1, n, generator=gen)
        for td in (lean, general):
            td.update({keys.OBJECTIVE: cost.clone(), keys.BETA: beta.clone(), keys.ACTION_RL: warm.clone()})
        lean, general = es(lean), general_path(es, general)
        for key in es.out_keys + [ES_COST_OK]:
            assert torch.equal(lean[key], general[key]), (t, key)
            assert lean[key].dtype == general[key].dtype and lean[key].shape == general[key].shape


def test_lean_path_keeps_a_flag_leaf_that_keeps_its_value_and_replaces_one_that_changes():
    es = BoundedES(ESConfig(n_params=3, form="parameter", dt=0.1, on_nonfinite="hold"), init_key=keys.ACTION_RL)
    td = primed(es, 1)
    td.update({keys.BETA: torch.zeros(1, 1), keys.ACTION_RL: torch.zeros(1, 3)})
    td = es(td)  # engages: a new engaged leaf, and the first cost flag
    engaged, cost_ok = td[keys.ES_ENGAGED], td[ES_COST_OK]
    assert engaged.tolist() == [[True]] and cost_ok.tolist() == [[True]]
    td = es(td)  # nothing changed: the same leaves
    assert td[keys.ES_ENGAGED] is engaged and td[ES_COST_OK] is cost_ok
    step = td[keys.ES_STEP]
    td.update({keys.BETA: torch.ones(1, 1), keys.OBJECTIVE: torch.full((1, 1), math.nan)})
    td = es(td)  # disengaged, cost held: new leaves with the new values; the old ones untouched
    assert td[keys.ES_ENGAGED].tolist() == [[False]] and td[ES_COST_OK].tolist() == [[False]]
    assert engaged.tolist() == [[True]] and cost_ok.tolist() == [[True]]
    assert td[keys.ES_STEP] is not step and td[keys.ES_STEP].item() == step.item() + 1  # the clock: always new


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("source", ["theta", "track", "warm"])
def test_lean_and_general_paths_refuse_the_same_nonfinite_state(bad, source):
    n = 4
    track = ("plant", "applied") if source == "track" else None
    es = BoundedES(
        ESConfig(n_params=n, form="parameter", amplitude="adaptive"),
        track_key=track,
        init_key=keys.ACTION_RL if source == "warm" else None,
    )
    messages = []
    for update in (es, lambda td: general_path(es, td)):
        td = primed(es, 1, engaged=source != "warm")
        values = torch.zeros(1, n)
        values[0, 2] = bad
        if source == "theta":
            td.set(keys.ES_THETA, values)
        elif source == "track":
            td.set(track, values)
        else:
            td.update({keys.ACTION_RL: values, keys.BETA: torch.zeros(1, 1)})
        with pytest.raises(NonFiniteStateError) as caught:
            update(td)
        messages.append(str(caught.value))
    assert messages[0] == messages[1]


def test_lean_path_takes_huge_finite_theta_as_finite():
    # the finiteness check must not overflow: a sum of float32 values near the maximum is infinite
    big = torch.full((1, 3), torch.finfo(torch.float32).max / 2)
    es = BoundedES(ESConfig(n_params=3, form="parameter", dt=1e-3))
    lean = es(primed(es, 1, theta=big.clone(), engaged=True))
    general = general_path(es, primed(es, 1, theta=big.clone(), engaged=True))
    assert torch.equal(lean[keys.ES_THETA], general[keys.ES_THETA]) and torch.isfinite(lean[keys.ES_THETA]).all()


def test_lean_and_general_paths_refuse_a_cost_of_the_wrong_shape_alike():
    es = BoundedES(ESConfig(n_params=2, form="parameter"))
    messages = []
    for update in (es, lambda td: general_path(es, td)):
        td = primed(es, 1, engaged=True)
        td.set(keys.OBJECTIVE, torch.rand(1, 2))
        with pytest.raises(ValueError, match="of shape") as caught:
            update(td)
        messages.append(str(caught.value))
    assert messages[0] == messages[1]


@pytest.mark.parametrize("steps", [[7, 7, 7, 7], [0, 5, 5, 123]])
def test_batched_path_with_equal_or_different_clocks_equals_each_env_alone(steps):
    # equal clocks take one row of phases for the whole batch; different ones (after a partial reset) one each
    es = BoundedES(
        ESConfig(
            n_params=6,
            form="parameter",
            dt=0.1,
            omega=3.0,
            k=15.0,
            amplitude="adaptive",
            amp_target=0.5,
            low=-1.0,
            high=1.0,
        )
    )
    costs = torch.rand(30, 4, generator=torch.Generator().manual_seed(4))
    batched = primed(es, 4, engaged=True)
    batched.set(keys.ES_STEP, torch.tensor(steps).reshape(4, 1))
    batched = run(es, batched, costs)
    for i, step in enumerate(steps):
        single = run(es, primed(es, 1, step=step, engaged=True), costs[:, i])
        for key in es.out_keys:
            assert torch.equal(single[key][0], batched[key][i]), (i, key)


@pytest.mark.parametrize("form", ["feedback", "parameter"])
def test_lean_path_phases_for_clocks_out_of_order_equal_the_general_path(form):
    # the lean path reads ω_i·n·Δt mod 2π from a table of 64 clocks: clocks before, inside, at its end and far
    # beyond it (a resumed run, another env driven by the same module) give what the general path computes
    es = BoundedES(ESConfig(n_params=22, form=form, omega=3.0, k=15.0, dt=0.1))
    for step in (0, 1000, 1063, 1064, 999, 5, 2**40, 63):
        lean = es(primed(es, 1, cost=0.3, step=step, engaged=True))
        general = general_path(es, primed(es, 1, cost=0.3, step=step, engaged=True))
        assert torch.equal(lean[keys.ACTION_ES], general[keys.ACTION_ES]), step


@pytest.mark.parametrize("form", ["feedback", "parameter"])
@pytest.mark.parametrize("layout", ["unbatched", "float64 theta"])
def test_lean_path_equals_the_general_path_for_an_unbatched_env_and_a_float64_theta(form, layout):
    # an env without a batch dimension (θ of shape (n,)) takes the lean path; a θ that is not the primer's float32
    # is handed to the general path, whose float64 add rounds its own way
    es = BoundedES(
        ESConfig(
            n_params=6, form=form, omega=3.0, k=15.0, dt=0.1, low=-0.3, high=0.3, amplitude="adaptive", amp_target=1.0
        ),
        init_key=keys.ACTION_RL,
    )
    gen = torch.Generator().manual_seed(6)
    tds = [primed(es, 1), primed(es, 1)]
    if layout == "unbatched":
        tds = [td[0] for td in tds]
    else:
        for td in tds:
            td.set(keys.ES_THETA, td[keys.ES_THETA].double())
    lean, general = tds
    for t in range(50):
        values = {
            keys.OBJECTIVE: torch.rand(1, generator=gen),
            keys.BETA: (torch.rand(1, generator=gen) < 0.2).float(),
            keys.ACTION_RL: torch.randn(6, generator=gen),
        }
        for td in (lean, general):
            td.update({k: v.reshape(td.batch_size + v.shape) for k, v in values.items()})
        lean, general = es(lean), general_path(es, general)
        for key in es.out_keys:
            assert torch.equal(lean[key], general[key]) and lean[key].dtype == general[key].dtype, (t, key)


@pytest.mark.parametrize(
    "change, warns",
    [
        ({}, True),  # A follows the measured cost (amp_rate 1): the phase turns at cost 0.683 before the target 1
        ({"amp_rate": 0.5}, False),  # a slower average: the quality benchmark's problem no longer stalls
        ({"cost_offset": 1.0}, False),  # y measured from the target: no turning point
    ],
)
def test_a_gain_schedule_whose_phase_turns_before_the_target_warns(change, warns):
    cfg = ESConfig(n_params=3, amplitude="adaptive", amp_target=1.0, amp_min=0.25, amp_max=4.0, amp_gain=0.5, **change)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        BoundedES(cfg)
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert bool(messages) == warns
    if warns:
        assert "amp_gain=0.5" in messages[0] and "0.683" in messages[0] and "cost_offset=1.0" in messages[0]

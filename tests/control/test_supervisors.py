import pytest
import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.control.supervisors import AlwaysES, AlwaysRL, HandoffOnce, Threshold


def run_sequence(supervisor, values=None, key=("diag", "v"), n_env=1):
    """β over a sequence of diagnostic values, carrying the supervisor's state like the env would."""
    state = {k: torch.zeros((n_env, *spec.shape), dtype=spec.dtype) for k, spec in supervisor.primer_specs().items()}
    betas = []
    for value in values:
        td = TensorDict({**state, key: torch.as_tensor(value, dtype=torch.float32).reshape(n_env, 1)}, [n_env])
        td = supervisor(td)
        betas.append(td[keys.BETA].squeeze(-1).tolist())
        state = {k: td[k] for k in state}
    return betas


def test_always_rl_and_always_es():
    assert run_sequence(AlwaysRL(), [0.0] * 3) == [[1.0]] * 3
    assert run_sequence(AlwaysES(), [0.0] * 3) == [[0.0]] * 3


def test_handoff_once_hands_over_at_the_given_step_for_good():
    assert run_sequence(HandoffOnce(2), [0.0] * 5) == [[1.0], [1.0], [0.0], [0.0], [0.0]]
    assert run_sequence(HandoffOnce(0), [0.0] * 2) == [[0.0], [0.0]]


def test_threshold_any_key_above():
    sup = Threshold([("diag", "x"), ("diag", "y")], threshold=1.0)
    td = TensorDict(
        {("diag", "x"): torch.tensor([[0.5], [1.5], [0.2]]), ("diag", "y"): torch.tensor([[0.9], [0.1], [1.0]])}, [3]
    )
    assert sup(td)[keys.BETA].squeeze(-1).tolist() == [1.0, 0.0, 0.0]  # either key at or over → ES


def test_threshold_below_and_hysteresis():
    sup = Threshold([("diag", "v")], threshold=0.9, es_when="below", hysteresis=0.05)
    seq = [0.99, 0.85, 0.92, 0.94, 0.96, 0.91, 0.89]
    assert run_sequence(sup, seq) == [[1.0], [0.0], [0.0], [0.0], [1.0], [1.0], [0.0]]
    plain = Threshold([("diag", "v")], threshold=0.9, es_when="below")
    assert run_sequence(plain, seq) == [[1.0], [0.0], [1.0], [1.0], [1.0], [1.0], [0.0]]


def test_contact_flag_switch_like_fetch():
    sup = Threshold([("diag", "contact")], threshold=0.5)
    td = TensorDict({("diag", "contact"): torch.tensor([[False], [True]])}, [2])
    assert sup(td)[keys.BETA].squeeze(-1).tolist() == [1.0, 0.0]


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: HandoffOnce(-1), "handoff_step"),
        (lambda: Threshold([], 1.0), "keys"),
        (lambda: Threshold([("a",)], 1.0, hysteresis=-1), "hysteresis"),
        (lambda: Threshold([("a",)], 1.0, es_when="x"), "es_when"),
    ],
)
def test_bad_arguments_name_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def envelope_predictor(td, action):
    """A made-up plant: the predicted mean envelope is the action's first component; it fails above 3, and the
    predicted reward is 1 − that envelope / 4."""
    env = action[..., :1]
    return TensorDict(
        {keys.STATUS: (env > 3).long(), ("diag", "x_mean"): env, keys.OBJECTIVE: 1 - env / 4}, action.shape[:-1]
    )


def predictive_td(actions, objective=None, es_mode=None):
    n = len(actions)
    td = TensorDict({keys.ACTION_RL: torch.tensor(actions, dtype=torch.float32)}, [n])
    if objective is not None:
        td[keys.OBJECTIVE] = torch.tensor(objective, dtype=torch.float32).reshape(n, 1)
    if es_mode is not None:
        td[keys.SUPERVISOR_ES_MODE] = torch.tensor(es_mode).reshape(n, 1)
    return td


def test_predictive_hands_off_on_a_predicted_failure_or_envelope_at_the_limit_only():
    from esdrl.control.supervisors import Predictive

    sup = Predictive(envelope_predictor, [("diag", "x_mean")], threshold=2.0)
    td = sup(predictive_td([[1.0], [1.99], [2.0], [2.5], [3.5]]))
    assert td[keys.BETA][:, 0].tolist() == [1.0, 1.0, 0.0, 0.0, 0.0]  # safe, safe, at the limit, above, fails
    assert td[keys.SUPERVISOR_PREDICTED][:, 0].tolist() == pytest.approx([0.75, 0.5025, 0.5, 0.375, 0.125])
    # the predicted reward option: also ES where u_RL is predicted to earn less than 0.6
    low = Predictive(envelope_predictor, [("diag", "x_mean")], threshold=2.0, reward_threshold=0.6)
    assert low(predictive_td([[1.0], [1.8]]))[keys.BETA][:, 0].tolist() == [1.0, 0.0]


def test_predictive_hands_back_only_when_rl_is_predicted_better_than_the_setting_in_force():
    from esdrl.control.supervisors import Predictive

    sup = Predictive(envelope_predictor, [("diag", "x_mean")], threshold=2.0, handback="better")
    assert keys.SUPERVISOR_ES_MODE in sup.primer_specs()
    # in ES mode: u_RL safe but worse than ES's setting (0.8) stays ES; better goes back; in RL mode: RL while safe
    td = sup(predictive_td([[1.0], [0.4], [1.0]], objective=[0.8, 0.8, 0.9], es_mode=[True, True, False]))
    assert td[keys.BETA][:, 0].tolist() == [0.0, 1.0, 1.0]
    assert td[keys.SUPERVISOR_ES_MODE][:, 0].tolist() == [True, False, False]
    with pytest.raises(ValueError, match="handback"):
        Predictive(envelope_predictor, [("diag", "x_mean")], threshold=2.0, handback="never")
    with pytest.raises(ValueError, match="predictor"):
        Predictive(None, [("diag", "x_mean")], threshold=2.0)


def test_progress_hands_over_only_once_the_distance_stops_falling_over_the_window():
    from esdrl.control.supervisors import Progress

    sup = Progress([("diag", "d2")], window=3, min_drop=0.01)
    d2 = [0.30, 0.28, 0.26, 0.24, 0.235, 0.234, 0.233, 0.232, 0.20, 0.15]
    # RL for the first window; then ES where d2 is not 1 cm below its value 3 steps earlier (steps 6, 7:
    # 0.233 against 0.24, 0.232 against 0.235), and back to RL once it falls again
    assert run_sequence(sup, d2, key=("diag", "d2")) == [[1.0]] * 6 + [[0.0], [0.0], [1.0], [1.0]]
    with pytest.raises(ValueError, match="window=0"):
        Progress([("diag", "d2")], window=0)
    with pytest.raises(ValueError, match="one key"):
        Progress([("diag", "a"), ("diag", "b")])


def test_a_latched_threshold_stays_in_es_mode_for_the_rest_of_the_episode():
    sup = Threshold([("diag", "contact")], threshold=0.5, latch=True)
    assert run_sequence(sup, [0, 0, 1, 0, 0, 1, 0], key=("diag", "contact")) == [[1.0], [1.0]] + [[0.0]] * 5


def test_progress_does_not_act_on_a_distance_already_at_its_target():
    from esdrl.control.supervisors import Progress

    sup = Progress([("diag", "d2")], window=2, satisfied=0.05)
    d2 = [0.04, 0.04, 0.04, 0.04, 0.08, 0.08, 0.08]  # at the goal (no stall to act on), then lost 8 cm away
    assert run_sequence(sup, d2, key=("diag", "d2")) == [[1.0]] * 4 + [[0.0]] * 3


def test_a_bank_gives_each_env_its_own_supervisors_decision_and_state():
    from esdrl.control.supervisors import SupervisorBank

    members = [
        AlwaysRL(),
        AlwaysES(),
        HandoffOnce(2),
        Threshold([("diag", "v")], 0.9, es_when="below", hysteresis=0.05),
    ]
    group = torch.tensor([3, 0, 2, 1, 3])
    bank = SupervisorBank(members, group)
    seq = [[0.99] * 5, [0.85] * 5, [0.92] * 5, [0.96] * 5]
    alone = [run_sequence(m, [[v[0]] * 5 for v in seq], n_env=5) for m in members]
    assert run_sequence(bank, seq, n_env=5) == [
        [alone[k][t][i] for i, k in enumerate(group.tolist())] for t in range(4)
    ]
    assert SupervisorBank([AlwaysRL(), AlwaysES()], torch.tensor([1, 0]))(TensorDict({}, [2]))[keys.BETA].tolist() == [
        [0.0],
        [1.0],
    ]
    with pytest.raises(ValueError, match=r"group indices \[0, 2\] are invalid; allowed: 0 … 1"):
        SupervisorBank([AlwaysRL(), AlwaysES()], torch.tensor([0, 2]))
    with pytest.raises(ValueError, match=r"batch \(3,\) is invalid; allowed: \(5,\)"):
        bank(TensorDict({("diag", "v"): torch.zeros(3, 1)}, [3]))

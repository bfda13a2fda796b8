import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs import TransformedEnv

from esdrl import keys
from esdrl.control import AlwaysES, BoundedES, ESConfig, HandoffOnce, HybridPolicy, Mixer, Threshold
from esdrl.plants.scalar import ScalarTVEnv


class ConstantActor(TensorDictModule):
    def __init__(self, value):
        super().__init__(lambda obs: torch.full_like(obs, value), in_keys=[keys.OBSERVATION], out_keys=[keys.ACTION_RL])


def test_mixer_selects_by_beta():
    td = TensorDict(
        {
            keys.BETA: torch.tensor([[1.0], [0.0]]),
            keys.ACTION_RL: torch.tensor([[1.0], [1.0]]),
            keys.ACTION_ES: torch.tensor([[-2.0], [-2.0]]),
        },
        [2],
    )
    assert Mixer()(td)[keys.ACTION].squeeze(-1).tolist() == [1.0, -2.0]
    with pytest.raises(ValueError, match="no RL actor"):
        Mixer(with_rl=False)(td)


def test_es_warm_started_from_rl_at_handoff_in_same_step():
    es = BoundedES(ESConfig(n_params=1, dt=0.01, alpha=1.0, omega=10.0, form="parameter"), init_key=keys.ACTION_RL)
    policy = HybridPolicy(HandoffOnce(2), es, actor=ConstantActor(3.0))
    env = TransformedEnv(ScalarTVEnv(batch_size=1, dt=0.01, seed=0, max_steps=None, x_max=1e6), policy.make_primer())
    td = env.rollout(5, policy)
    beta = td[keys.BETA].squeeze().tolist()
    action = td[keys.ACTION].squeeze()
    assert beta == [1.0, 1.0, 0.0, 0.0, 0.0]
    assert action[:2].tolist() == [3.0, 3.0]
    step_bound = float(es.max_step.max())
    assert abs(action[2].item() - 3.0) <= step_bound + 1e-6  # first ES action starts from the RL action
    assert (action[3:] - action[2:-1]).abs().max() <= step_bound + 1e-6


def test_rewarm_at_every_handoff():
    es = BoundedES(ESConfig(n_params=1, dt=0.01, form="parameter"), init_key=keys.ACTION_RL)
    sup = Threshold([("diag", "x")], threshold=0.0, es_when="below")  # ES whenever x ≤ 0
    policy = HybridPolicy(sup, es, actor=ConstantActor(1.0))
    td = TensorDict(
        {
            keys.OBSERVATION: torch.zeros(1, 1),
            ("diag", "x"): torch.tensor([[-1.0]]),
            keys.OBJECTIVE: torch.zeros(1, 1),
            keys.ES_THETA: torch.full((1, 1), 50.0),
            keys.ES_STEP: torch.zeros(1, 1, dtype=torch.long),
            keys.ES_ENGAGED: torch.zeros(1, 1, dtype=torch.bool),
        },
        [1],
    )
    out = policy(td)
    assert abs(out[keys.ACTION].item() - 1.0) < 1.0  # warm-started at 1.0, not the stale θ = 50
    out.set(("diag", "x"), torch.tensor([[1.0]]))
    out = policy(out)  # back to RL: ES disengages
    assert out[keys.ACTION].item() == 1.0 and not out[keys.ES_ENGAGED].item()


def test_always_es_without_actor():
    es = BoundedES(ESConfig(n_params=1, dt=1e-3))
    policy = HybridPolicy(AlwaysES(), es)
    env = TransformedEnv(ScalarTVEnv(batch_size=3, seed=0), policy.make_primer())
    td = env.rollout(4, policy)
    assert torch.equal(td[keys.ACTION], td[keys.ACTION_ES])
    assert (td[keys.BETA] == 0).all()


def test_the_residual_mixer_adds_es_where_beta_is_zero_and_clips_to_the_bounds():
    from esdrl.control.hybrid import Mixer

    mixer = Mixer(mix="residual", low=torch.tensor([-1.0, -1.0]), high=torch.tensor([1.0, 1.0]))
    td = TensorDict(
        {
            keys.BETA: torch.tensor([[1.0], [0.0], [0.0]]),
            keys.ACTION_RL: torch.tensor([[0.5, 0.5], [0.5, -0.2], [0.9, -0.9]]),
            keys.ACTION_ES: torch.tensor([[0.3, 0.3], [0.3, 0.1], [0.3, -0.3]]),
        },
        [3],
    )
    assert mixer(td)[keys.ACTION].flatten().tolist() == pytest.approx([0.5, 0.5, 0.8, -0.1, 1.0, -1.0], abs=1e-6)
    with pytest.raises(ValueError, match="mix='blend' is invalid"):
        Mixer(mix="blend")
    with pytest.raises(ValueError, match="needs an actor and the action bounds"):
        Mixer(with_rl=False, mix="residual", low=-1.0, high=1.0)

"""Closed-loop evaluation: recorded shapes, values from the reset, input-side keys; the grouped actor's routing."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded

from esdrl import keys
from esdrl.harness.evaluation import GroupedActor, run_closed_loop
from esdrl.hparams import NetworkConfig
from esdrl.plants.scalar import ScalarTVEnv
from esdrl.training.networks import FlatMLP, make_actor

X = ("plant", "step")


class ConstantAction(TensorDictModule):
    def __init__(self, value: float, out_key=keys.ACTION):
        net = torch.nn.Linear(1, 1)
        with torch.no_grad():
            net.weight.zero_()
            net.bias.fill_(value)
        super().__init__(net, in_keys=[keys.OBSERVATION], out_keys=[out_key])


def test_traces_are_stacked_per_step_and_from_reset_starts_at_the_reset():
    env = ScalarTVEnv(batch_size=2, seed=0, max_steps=50)
    trace = run_closed_loop(
        env, ConstantAction(0.1), 5, (X, keys.OBSERVATION, keys.ACTION), progress=False, from_reset=(X,)
    )
    assert trace[keys.OBSERVATION].shape == (2, 5, 1)
    assert trace[X][..., 0].tolist() == [[0, 1, 2, 3, 4, 5]] * 2  # the reset's step 0, then after each step
    assert torch.equal(trace[keys.ACTION], torch.full((2, 5, 1), 0.1))  # read from the input: not in "next"


@pytest.mark.parametrize("layer_norm", [True, False])
def test_grouped_actor_gives_each_env_its_own_actors_action(layer_norm):
    torch.manual_seed(0)
    spec = Bounded(-2.0, 2.0, shape=(2,), dtype=torch.float32)
    config = NetworkConfig(width=8, depth=2, layer_norm=layer_norm)
    nets = [FlatMLP([torch.Size([3])], 2, config) for _ in range(3)]
    group = torch.tensor([2, 0, 1, 2, 0])
    obs = torch.randn(5, 3)
    out = GroupedActor(nets, spec, group)(TensorDict({keys.OBSERVATION: obs}, [5]))[keys.ACTION_RL]
    for env, k in enumerate(group.tolist()):
        alone = make_actor(torch.Size([3]), spec, config, out_key=keys.ACTION_RL, net=nets[k])
        expected = alone(TensorDict({keys.OBSERVATION: obs[env : env + 1]}, [1]))[keys.ACTION_RL][0]
        torch.testing.assert_close(out[env], expected, rtol=1e-5, atol=1e-6)


def test_a_finished_rollout_is_logged_with_its_label(caplog):
    import logging

    env = ScalarTVEnv(batch_size=3, seed=0)
    policy = lambda td: td.set("action", torch.zeros(3, 1))
    with caplog.at_level(logging.INFO, logger="esdrl.harness.evaluation"):
        run_closed_loop(env, policy, 5, ("observation",), progress=False, desc="study es seed 0")
    assert any(r.getMessage().startswith("study es seed 0: 5 steps of 3 envs done in") for r in caplog.records)

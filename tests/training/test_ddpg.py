import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SoftUpdate

from esdrl.training.ddpg import DDPGAgent, DDPGConfig
from esdrl.training.networks import NetworkConfig


def fixed_batch(n=64, obs=3, act=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(n, obs, generator=g),
            "action": torch.rand(n, act, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(n, obs, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        [n],
    )


def make_agent(**kw):
    torch.manual_seed(0)
    cfg = DDPGConfig(**{"actor_lr": 1e-3, "critic_lr": 1e-3, "network": NetworkConfig(32, 2), **kw})
    return DDPGAgent(torch.Size([3]), Bounded(-2.0, 2.0, shape=(2,)), cfg)


def test_critic_loss_falls_on_a_fixed_batch():
    agent = make_agent()
    batch = fixed_batch()
    first = agent.update(batch)["loss_value"]
    for _ in range(200):
        last = agent.update(batch)["loss_value"]
    assert last < 0.3 * first


def test_targets_move_by_tau():
    agent = make_agent(tau=0.1)
    loss = agent.loss
    before_target = loss.target_value_network_params.clone()
    agent.update(fixed_batch())
    online = loss.value_network_params
    target = loss.target_value_network_params
    for key in before_target.keys(True, True):
        expected = 0.9 * before_target[key] + 0.1 * online[key]
        assert torch.allclose(target[key], expected, atol=1e-6), key
    assert agent.updates == 1


def test_fused_soft_update_matches_torchrl_soft_update_after_a_state_is_loaded():
    trained = make_agent(tau=0.1)
    for _ in range(3):
        trained.update(fixed_batch(seed=1))
    fused, reference = make_agent(tau=0.1), make_agent(tau=0.1)
    reference.target_updater = SoftUpdate(reference.loss, tau=0.1)
    for agent in (fused, reference):
        agent.load_state_dict(trained.state_dict())  # in place: the fused updater's tensor lists must still alias
        for _ in range(2):
            agent.update(fixed_batch(seed=2))
    for name in ("target_actor_network_params", "target_value_network_params"):
        got, want = getattr(fused.loss, name), getattr(reference.loss, name)
        before = getattr(trained.loss, name)
        for key in want.keys(True, True):
            assert torch.allclose(got[key], want[key], atol=1e-7), (name, key)
            if got[key].is_floating_point() and key[-1] in ("weight", "bias"):
                assert not torch.allclose(want[key], before[key]), (name, key)  # the targets did move


def test_actor_output_within_bounds_and_noise_only_when_exploring():
    agent = make_agent(noise_sigma=0.5)
    td = TensorDict({"observation": torch.randn(256, 3) * 100}, [256])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a = agent.exploration_policy(td.clone())["action"]
        b = agent.exploration_policy(td.clone())["action"]
    assert torch.equal(a, b) and a.abs().max() <= 2.0
    with set_exploration_type(ExplorationType.RANDOM):
        c = agent.exploration_policy(td.clone())["action"]
    assert not torch.equal(a, c) and c.abs().max() <= 2.0  # projected back into the action spec
    clean = agent.actor(td.clone())["action"]
    noisy = agent.exploration_policy(td.clone())["action"]
    inside = clean.abs() < 1.0
    assert (noisy - clean)[inside].std().item() == pytest.approx(0.5 * 2.0, rel=0.2)  # σ in half-range units


def test_state_dict_round_trip():
    agent = make_agent()
    for _ in range(5):
        agent.update(fixed_batch())
    clone = make_agent()
    clone.load_state_dict(agent.state_dict())
    batch = fixed_batch(seed=1)
    assert torch.equal(agent.actor(batch.clone())["action"], clone.actor(batch.clone())["action"])
    torch.manual_seed(3)
    a = agent.update(batch)
    b = clone.update(batch)
    assert a == b


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"gamma": 1.0}, "gamma"),
        ({"tau": 0.0}, "tau"),
        ({"actor_lr": -1}, "actor_lr"),
        ({"noise_sigma": -0.1}, "noise_sigma"),
    ],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        DDPGConfig(**kwargs)


def test_action_penalty_is_added_to_the_actor_loss_of_the_updated_critic():
    agent = make_agent(action_l2=0.7)
    batch = fixed_batch()
    twin = make_agent(action_l2=0.7)  # the same seed: the same nets and optimisers
    value_loss, _ = twin.loss.loss_value(batch)  # the critic step update() takes before the actor's
    twin.critic_optim.zero_grad()
    value_loss.backward()
    twin.critic_optim.step()
    raw = twin.actor[0].module(batch["observation"])
    expected = twin.loss.loss_actor(batch)[0] + 0.7 * raw.tanh().pow(2).mean()
    assert agent.update(batch)["loss_actor"] == pytest.approx(float(expected), rel=1e-5)


def test_held_penalty_weighs_only_the_components_the_env_holds():
    agent = make_agent(action_l2=0.7, held_l2=3.0)
    agent.active_actions = torch.tensor([True, False])  # the env holds component 1
    batch = fixed_batch()
    twin = make_agent(action_l2=0.7, held_l2=3.0)
    value_loss, _ = twin.loss.loss_value(batch)
    twin.critic_optim.zero_grad()
    value_loss.backward()
    twin.critic_optim.step()
    squared = twin.actor[0].module(batch["observation"]).tanh().pow(2)
    expected = twin.loss.loss_actor(batch)[0] + 0.7 * squared.mean() + (squared * torch.tensor([0.0, 3.0])).mean()
    assert agent.update(batch)["loss_actor"] == pytest.approx(float(expected), rel=1e-5)


def test_held_penalty_pulls_the_held_output_to_zero_and_follows_the_mask():
    mask = torch.tensor([True, False])
    agents = {w: make_agent(held_l2=w) for w in (0.0, 5.0)}
    batch = fixed_batch()
    for agent in agents.values():
        agent.active_actions = mask  # shared: the env's own mask tensor
        with torch.no_grad():  # start both far off zero in the held component
            agent.actor[0].module.body[-1].bias.copy_(torch.tensor([0.0, 1.5]))
        for _ in range(400):
            agent.update(batch)
    held = {w: agent.actor[0].module(batch["observation"])[:, 1].tanh().abs().mean() for w, agent in agents.items()}
    assert held[5.0] < 0.5 < held[0.0], held
    mask.fill_(True)  # the hold lifts (Phase II): no penalty, the loss is DDPG's own
    agent = agents[5.0]
    assert agent._held_weights() is None


def test_held_penalty_must_be_non_negative():
    with pytest.raises(ValueError, match="held_l2"):
        DDPGConfig(held_l2=-1.0)

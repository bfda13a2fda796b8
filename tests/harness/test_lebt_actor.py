"""The LEBT actor file: it reads the raw profile, and the saved actor acts exactly as the one it was saved from."""

import torch

from esdrl import keys
from esdrl.harness.lebt_actor import ProfilePreprocess, load_actor, policy_actor, save_actor
from esdrl.hparams import NetworkConfig
from esdrl.plants.lebt.env import LEBTEnv
from esdrl.training.networks import FlatMLP


def test_saved_actor_reads_the_raw_profile_and_round_trips(tmp_path):
    torch.manual_seed(0)
    loc, scale = torch.zeros(4, 10), torch.full((4, 10), 1e-2)
    net = FlatMLP([loc.shape], 22, NetworkConfig(8, 1))
    pre = ProfilePreprocess(400, loc, scale)
    path = save_actor(net, NetworkConfig(8, 1), pre, 0.5, tmp_path / "actor.pt")
    td = LEBTEnv(batch_size=3, seed=0, initial_condition="random").reset()
    mine = policy_actor(net, pre, 0.5, out_key=keys.ACTION)(td.clone()).get(keys.ACTION)
    loaded = load_actor(path, out_key=keys.ACTION)(td.clone()).get(keys.ACTION)
    assert torch.equal(mine, loaded) and float(loaded.abs().max()) <= 0.5
    assert torch.equal(pre(td.get(keys.OBSERVATION)), (td.get(keys.OBSERVATION)[..., ::400] - loc) / scale)


def test_a_missing_actor_file_names_its_path(tmp_path):
    import pytest

    from esdrl.training.policies import ActorFileError

    with pytest.raises(ActorFileError, match="nothing.pt.* does not exist; train one with experiment=lebt_train"):
        load_actor(tmp_path / "nothing.pt")

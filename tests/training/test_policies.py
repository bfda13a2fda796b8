import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from esdrl import keys
from esdrl.hparams import NetworkConfig
from esdrl.provenance import write_manifest
from esdrl.training.networks import FlatMLP
from esdrl.training.policies import ActorFileError, ObsNorm, load_actor, policy_actor, save_actor

SPEC = Bounded(torch.tensor([-2.0, 0.0]), torch.tensor([2.0, 1.0]), shape=(2,))


def test_saved_actor_loads_with_its_bounds_and_normalisation(tmp_path):
    torch.manual_seed(0)
    net = FlatMLP([torch.Size([3])], 2, NetworkConfig(8, 1, layer_norm=False))
    norm = ObsNorm(torch.tensor([1.0, 2.0, 3.0]), torch.tensor([0.5, 1.0, 2.0]), clip=5.0)
    path = save_actor(net, NetworkConfig(8, 1, layer_norm=False), SPEC, norm, tmp_path / "a" / "actor.pt")
    loaded = load_actor(path, out_key=keys.ACTION)
    obs = torch.randn(6, 3) * 10
    expected = policy_actor(net, SPEC, norm, out_key=keys.ACTION)(TensorDict({keys.OBSERVATION: obs}, [6]))
    got = loaded(TensorDict({keys.OBSERVATION: obs}, [6]))
    assert torch.equal(got[keys.ACTION], expected[keys.ACTION])
    assert (got[keys.ACTION][:, 1] >= 0).all() and (got[keys.ACTION][:, 0].abs() <= 2).all()


def test_obs_norm_clips():
    norm = ObsNorm(torch.zeros(2), torch.ones(2), clip=1.0)
    assert torch.equal(norm(torch.tensor([3.0, -0.5])), torch.tensor([1.0, -0.5]))


def test_a_missing_file_names_the_path_and_the_hint(tmp_path):
    with pytest.raises(ActorFileError, match="none.pt.*train it"):
        load_actor(tmp_path / "none.pt", train_hint="train it")


def test_relative_actor_paths_are_the_shipped_files_unless_found_from_the_cwd(tmp_path, monkeypatch):
    from esdrl.resources import PACKAGE_ROOT
    from esdrl.training.policies import shipped_path

    monkeypatch.chdir(tmp_path)
    assert shipped_path("checkpoints/fetch/actor.pt") == PACKAGE_ROOT / "checkpoints" / "fetch" / "actor.pt"
    assert shipped_path("checkpoints/fetch/actor.pt").is_file()
    assert shipped_path(str(tmp_path / "a.pt")) == tmp_path / "a.pt"
    (tmp_path / "mine.pt").write_bytes(b"")
    assert shipped_path("mine.pt") == tmp_path / "mine.pt"  # a file of the current folder wins


def shipped_pair(folder):
    """Two valid actor files in ``folder`` with a manifest recording their hashes."""
    for i, name in enumerate(("seed0.pt", "seed1.pt")):
        torch.manual_seed(i)
        save_actor(FlatMLP([torch.Size([3])], 2, NetworkConfig(8, 1)), NetworkConfig(8, 1), SPEC, None, folder / name)
    write_manifest(folder, {"note": "test"})
    return folder / "seed0.pt", folder / "seed1.pt"


def test_an_actor_swapped_for_another_valid_one_is_refused_naming_the_file_and_manifest(tmp_path):
    first, second = shipped_pair(tmp_path)
    load_actor(first)  # matches its manifest
    first.write_bytes(second.read_bytes())
    with pytest.raises(
        ActorFileError, match=r"seed0.pt' does not match its manifest .*manifest.json.*replaced or damaged"
    ):
        load_actor(first)


def test_a_truncated_or_foreign_file_is_an_error_naming_the_file(tmp_path):
    path = tmp_path / "actor.pt"
    save_actor(FlatMLP([torch.Size([3])], 2, NetworkConfig(8, 1)), NetworkConfig(8, 1), SPEC, None, path)
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ActorFileError, match=r"actor file '.*actor.pt' cannot be read \("):
        load_actor(path)
    torch.save({"weights": torch.zeros(2)}, path)
    with pytest.raises(ActorFileError, match=r"actor.pt' holds no actor"):
        load_actor(path)

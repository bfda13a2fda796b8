import pytest
import torch
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import check_env_specs

from esdrl import keys
from esdrl.plants.batching import done_specs
from esdrl.transforms.decimation import ObservationDecimation


class ProfileEnv(EnvBase):
    """A minimal env with a (4, 10) profile observation, to test the transform alone."""

    def __init__(self):
        super().__init__(batch_size=torch.Size([2]))
        self.observation_spec = Composite({keys.OBSERVATION: Unbounded(shape=(2, 4, 10))}, shape=(2,))
        self.action_spec = Bounded(-1.0, 1.0, shape=(2, 1))
        self.reward_spec = Unbounded(shape=(2, 1))
        self.full_done_spec = done_specs(self.batch_size)

    def _profile(self):
        return torch.arange(40.0).reshape(4, 10).expand(2, 4, 10).clone()

    def _reset(self, td=None, **kw):
        return self.observation_spec.zero().update({keys.OBSERVATION: self._profile()})

    def _step(self, td):
        out = self.full_done_spec.zero().update({keys.OBSERVATION: self._profile(), keys.REWARD: torch.zeros(2, 1)})
        return out

    def _set_seed(self, seed):
        pass


def test_keeps_every_kth_point_on_reset_and_step():
    env = TransformedEnv(ProfileEnv(), ObservationDecimation(3))
    check_env_specs(env)
    assert env.observation_spec[keys.OBSERVATION].shape == (2, 4, 4)
    reset = env.reset()[keys.OBSERVATION]
    assert reset[0, 1].tolist() == [10.0, 13.0, 16.0, 19.0]
    step = env.rand_step(env.reset())["next", keys.OBSERVATION]
    assert torch.equal(step, reset)


def test_bad_k_raises():
    with pytest.raises(ValueError, match="k="):
        ObservationDecimation(0)

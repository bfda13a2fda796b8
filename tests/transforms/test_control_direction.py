import math

import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from esdrl import keys
from esdrl.plants.scalar import B_KEY, ScalarTVEnv
from esdrl.transforms.control_direction import ControlDirectionDrift


def test_b_follows_cosine_at_interval_midpoints_per_env_f():
    dt = 0.01
    f = torch.tensor([0.5, 5.0])
    env = TransformedEnv(ScalarTVEnv(batch_size=2, dt=dt, seed=0, max_steps=None), ControlDirectionDrift(2.0, f, dt))
    check_env_specs(env)
    td = env.rollout(40, break_when_any_done=False)
    b = td["next", "plant", "b"][..., 0].double()
    t = (torch.arange(40, dtype=torch.float64) + 0.5) * dt
    expected = 2.0 * torch.cos(2 * math.pi * f.double()[:, None] * t)
    assert torch.allclose(b, expected, atol=1e-6)
    assert b[1].min() < -1.9  # the high-f env changes sign within the window


def test_drift_changes_the_trajectory():
    dt = 0.01
    base = ScalarTVEnv(dt=dt, seed=0, x0_low=0.3, x0_high=0.3, max_steps=None)
    drifted = TransformedEnv(
        ScalarTVEnv(dt=dt, seed=0, x0_low=0.3, x0_high=0.3, max_steps=None), ControlDirectionDrift(1.0, 10.0, dt)
    )

    def policy(td):
        return td.set(keys.ACTION, torch.ones(1, 1))

    a = base.rollout(30, policy)["next", keys.OBSERVATION]
    b = drifted.rollout(30, policy)["next", keys.OBSERVATION]
    assert not torch.allclose(a, b)
    assert drifted.rollout(2, policy)["next", B_KEY][0, 0].item() == pytest.approx(
        math.cos(2 * math.pi * 10 * 0.005), rel=1e-5
    )


@pytest.mark.parametrize("kwargs, field", [({"f": -1.0, "dt": 0.1}, "f"), ({"f": 1.0, "dt": 0.0}, "dt")])
def test_bad_values_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ControlDirectionDrift(1.0, **kwargs)

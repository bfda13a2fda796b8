"""FetchPush plant (paper, robot block pushing): batched TorchRL env, contact flag c_t, dense reward."""

from esdrl.plants.fetch.notices import drop_adroit_notice

drop_adroit_notice()  # before anything below imports gymnasium_robotics

from esdrl.plants.fetch.contact import BlockContact  # noqa: E402
from esdrl.plants.fetch.env import FetchPushEnv, FetchStatus, env_seeds, make_fetch_env, table_top_bounds  # noqa: E402
from esdrl.plants.fetch.reward import push_terms  # noqa: E402
from esdrl.plants.fetch.stepper import PushStepper  # noqa: E402

__all__ = [
    "BlockContact",
    "FetchPushEnv",
    "FetchStatus",
    "env_seeds",
    "make_fetch_env",
    "PushStepper",
    "push_terms",
    "table_top_bounds",
]

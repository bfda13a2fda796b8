"""CPU milliseconds per DDPG update (``DDPGAgent.update``: critic step, actor step with action L2, soft update) at
batch 256 on FetchPush-shaped data (28-dim observation, 4 actions), the shipped FetchPush recipe's 3 × 256 plain
nets with the running normaliser, hidden layers in float32 and in bfloat16, side by side in one run (process CPU
time, so a loaded machine's waiting does not count; the rows take turns ``--rounds`` times). Usage::

    python scripts/bench_ddpg_update.py [--updates 30] [--rounds 3]
"""

import argparse
import statistics
import time

import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from esdrl.hparams import DDPGConfig, NetworkConfig
from esdrl.provenance import cpu_model
from esdrl.training.ddpg import DDPGAgent


def batch(n: int = 256) -> TensorDict:
    done = torch.zeros(n, 1, dtype=torch.bool)
    return TensorDict(
        {
            "observation": torch.randn(n, 28),
            "action": torch.rand(n, 4) * 2 - 1,
            "next": {
                "observation": torch.randn(n, 28),
                "reward": -torch.ones(n, 1),
                "done": done,
                "terminated": done.clone(),
            },
        },
        [n],
    )


def cpu_ms_per_update(agent: DDPGAgent, updates: int) -> float:
    batches = [batch() for _ in range(updates)]
    start = time.process_time()
    for b in batches:
        agent.update(b)
    return (time.process_time() - start) / updates * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--updates", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    agents = {}
    for dtype in ("float32", "bfloat16"):
        cfg = DDPGConfig(
            gamma=0.98,
            actor_lr=1e-3,
            critic_lr=1e-3,
            batch_size=256,
            tau=0.05,
            action_l2=1.0,
            obs_norm=True,
            network=NetworkConfig(256, 3, layer_norm=False, hidden_dtype=dtype),
        )
        agents[dtype] = DDPGAgent(torch.Size([28]), Bounded(-1.0, 1.0, shape=(4,)), cfg)
        cpu_ms_per_update(agents[dtype], 5)  # warm-up
    times = {dtype: [] for dtype in agents}
    for _ in range(args.rounds):
        for dtype, agent in agents.items():
            times[dtype].append(cpu_ms_per_update(agent, args.updates))
    print(f"# DDPG update, batch 256, 3 x 256 plain nets, 1 thread, CPU {cpu_model()}")
    base = statistics.median(times["float32"])
    for dtype, values in times.items():
        median = statistics.median(values)
        print(
            f"{dtype}: {median:.1f} ms CPU per update (rounds {', '.join(f'{v:.1f}' for v in values)}); "
            f"{median / base:.2f}x float32"
        )


if __name__ == "__main__":
    main()

"""Reach and success rates of a FetchPush training run's latest checkpoint, while it trains or after.

Loads ``<run_dir>/checkpoints/last.pt`` (the trainer's checkpoint, written atomically, so a run in progress can be
read), rebuilds the run's actor behind its input normalisation from the config that ``experiment=fetch_train``
plus the given overrides compose (pass the overrides the run was started with), and evaluates the deterministic
actor on fresh stationary-goal episodes. Usage::

    python scripts/eval_fetch_run.py outputs/fetch_train/main [agent.action_l2=0.05 ...] [--episodes 100]
"""
import argparse
import json
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from esdrl import keys
from esdrl.config import register_configs
from esdrl.experiments.fetch_train import evaluate_stationary, make_fetch_plant, observation_stats, policy_actor
from esdrl.training import checkpoint
from esdrl.training.networks import actor_net
from esdrl.training.run import agent_for
from esdrl.training.trainer import CHECKPOINT_NAME

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides the run was started with")
    parser.add_argument("--episodes", type=int, default=None, help="default: experiment.eval.episodes")
    args = parser.parse_args()
    torch.set_num_threads(1)
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=fetch_train", *args.overrides])
    exp = cfg.experiment
    state = checkpoint.load(args.run_dir / "checkpoints" / CHECKPOINT_NAME)
    env = make_fetch_plant(cfg.plant, 1, 0)
    agent = agent_for(env, OmegaConf.to_object(cfg.agent))
    env.close()
    agent.load_state_dict(state["agent"])
    norm = observation_stats(cfg.plant, exp.obs_norm_frames, exp.seed) if exp.obs_norm_frames else None
    policy = policy_actor(actor_net(agent.actor), norm, out_key=keys.ACTION)
    episodes = args.episodes or exp.eval.episodes
    metrics = evaluate_stationary(cfg.plant, policy, episodes, exp.eval.steps, exp.eval.seed)
    print(json.dumps({"run_dir": str(args.run_dir), "frames": int(state["frames"]), **metrics}, indent=2))


if __name__ == "__main__":
    main()

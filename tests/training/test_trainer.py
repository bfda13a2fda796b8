import functools

import pytest
import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.plants.scalar import ScalarTVEnv
from esdrl.rng import seed_everything
from esdrl.training.ddpg import DDPGAgent, DDPGConfig
from esdrl.training.networks import NetworkConfig
from esdrl.training.replay import ReplayConfig, make_replay_buffer
from esdrl.training.run import train_agent
from esdrl.training.trainer import DDPGTrainer, TrainConfig, valid_transitions

AGENT = DDPGConfig(actor_lr=1e-3, critic_lr=1e-3, batch_size=16, network=NetworkConfig(16, 1))
BUFFER = ReplayConfig(size=1000)


def scalar_env():
    return ScalarTVEnv(batch_size=2, seed=0, max_steps=15)  # episodes cross batch boundaries


def train(run_dir, total, resume=False, checkpoint_every=40, buffer=BUFFER, hooks=(), make_env=scalar_env):
    seed_everything(0)
    env = make_env()
    cfg = TrainConfig(
        total_frames=total,
        frames_per_batch=20,
        init_random_frames=20,
        updates_per_batch=3,
        checkpoint_every=checkpoint_every,
        progress=False,
    )
    return train_agent(env, AGENT, buffer, cfg, run_dir, resume=resume, hooks=hooks)


class CountingHook:
    """Counts batches and the frames it saw; asks to stop once it has seen ``stop_after`` batches."""

    name = "counter"

    def __init__(self, stop_after=None):
        self.batches, self.frames_seen, self.stop_after = 0, [], stop_after

    def on_batch(self, trainer, data):
        self.batches += 1
        self.frames_seen.append(trainer.frames)
        if self.stop_after is not None and self.batches >= self.stop_after:
            trainer.stop_requested = True

    def state_dict(self):
        return {"batches": self.batches}

    def load_state_dict(self, state):
        self.batches = state["batches"]


def test_hook_sees_every_batch_and_its_state_survives_resume(tmp_path):
    hook = CountingHook()
    train(tmp_path, total=60, hooks=(hook,))
    assert hook.frames_seen == [20, 40, 60]
    resumed = CountingHook()
    train(tmp_path, total=100, resume=True, hooks=(resumed,))
    assert resumed.batches == 5 and resumed.frames_seen == [80, 100]


def test_hook_can_stop_the_run_and_the_stop_is_checkpointed(tmp_path):
    _, summary = train(tmp_path, total=200, checkpoint_every=0, hooks=(CountingHook(stop_after=2),))
    assert summary["frames"] == 40
    from esdrl.training import checkpoint

    assert checkpoint.load(tmp_path / "checkpoints" / "last.pt")["frames"] == 40


def test_resume_without_the_hook_state_is_refused(tmp_path):
    train(tmp_path, total=40)
    with pytest.raises(ValueError, match="no state for hooks"):
        train(tmp_path, total=60, resume=True, hooks=(CountingHook(),))


@pytest.mark.parametrize("storage", ["tensor", "memmap"])
def test_resume_matches_uninterrupted_run(tmp_path, storage):
    buffer = ReplayConfig(size=1000, storage=storage)
    full, full_summary = train(tmp_path / "full", total=100, buffer=buffer)
    # "killed" after 60 frames (its checkpoint is at 60), then resumed to 100 in the same folder
    train(tmp_path / "cut", total=60, buffer=buffer)
    resumed, resumed_summary = train(tmp_path / "cut", total=100, resume=True, buffer=buffer)
    assert resumed_summary["frames"] == full_summary["frames"] == 100
    assert resumed.updates == full.updates
    x = torch.linspace(-1, 1, 7)[:, None]
    a = full.actor(TensorDict({"observation": x}, [7]))["action"]
    b = resumed.actor(TensorDict({"observation": x}, [7]))["action"]
    assert torch.equal(a, b)
    assert resumed_summary["recent_reward"] == full_summary["recent_reward"]


def test_same_seed_same_numbers(tmp_path):
    _, a = train(tmp_path / "a", total=60)
    _, b = train(tmp_path / "b", total=60)
    assert a == b


def test_invalid_transitions_are_masked():
    td = TensorDict(
        {
            "observation": torch.tensor([[0.0], [float("nan")], [1.0]]),
            "next": {"observation": torch.tensor([[0.0], [0.0], [float("inf")]]), "reward": torch.zeros(3, 1)},
        },
        [3],
    )
    assert valid_transitions(td).tolist() == [True, False, False]


def stored_after_one_batch(tmp_path, data, store_keys=None):
    """The replay buffer after the trainer has stored one collected batch ``data``."""
    buffer = make_replay_buffer(BUFFER, 4)
    env = ScalarTVEnv(batch_size=2, seed=0)
    agent = DDPGAgent(torch.Size([1]), env.action_spec_unbatched, AGENT)
    keys_of = store_keys(agent) if store_keys else None
    DDPGTrainer(env, agent, buffer, TrainConfig(), tmp_path, store_keys=keys_of)._store(data)
    return buffer[:]


def test_stored_pieces_end_at_the_batch_end_and_at_episode_ends(tmp_path):
    done = torch.zeros(2, 5, 1, dtype=torch.bool)
    done[0, 1] = True  # env 0's episode ends at its second step
    data = TensorDict(
        {
            "observation": torch.zeros(2, 5, 1),
            "next": {"observation": torch.zeros(2, 5, 1), "reward": torch.zeros(2, 5, 1), "done": done},
        },
        [2, 5],
    )
    stored = stored_after_one_batch(tmp_path, data)[keys.SEGMENT_END].reshape(-1).tolist()
    assert stored == [False, True, False, False, True] + [False] * 4 + [True]


def test_buffer_keeps_only_the_keys_it_is_told(tmp_path):
    data = TensorDict(
        {
            "observation": torch.zeros(2, 3, 1),
            ("diag", "x"): torch.zeros(2, 3, 1),
            "next": {
                "observation": torch.zeros(2, 3, 1),
                "reward": torch.zeros(2, 3, 1),
                "done": torch.zeros(2, 3, 1, dtype=torch.bool),
                ("diag", "x"): torch.zeros(2, 3, 1),
            },
        },
        [2, 3],
    )
    stored = stored_after_one_batch(tmp_path, data, lambda agent: (*agent.loss.in_keys, keys.SEGMENT_END))
    stored = set(stored.keys(True, True)) - {"index"}  # the buffer's own bookkeeping
    assert stored == {"observation", ("next", "observation"), ("next", "reward"), ("next", "done"), keys.SEGMENT_END}


def train_pipelined(run_dir, total, resume=False):
    seed_everything(0)
    env_fn = functools.partial(ScalarTVEnv, batch_size=2, seed=0, max_steps=15)
    cfg = TrainConfig(
        total_frames=total,
        frames_per_batch=20,
        init_random_frames=30,
        updates_per_batch=3,
        checkpoint_every=40,
        progress=False,
        collection="pipelined",
    )
    return train_agent(env_fn, AGENT, BUFFER, cfg, run_dir, resume=resume)


def actions_of(agent):
    x = torch.linspace(-1, 1, 7)[:, None]
    return agent.actor(TensorDict({"observation": x}, [7]))["action"]


def test_pipelined_collection_is_deterministic_and_resumes_exactly(tmp_path):
    full, full_summary = train_pipelined(tmp_path / "full", total=100)
    again, again_summary = train_pipelined(tmp_path / "again", total=100)
    assert again_summary == full_summary and torch.equal(actions_of(again), actions_of(full))
    train_pipelined(tmp_path / "cut", total=60)  # "killed" at 60 frames, then resumed to 100
    resumed, resumed_summary = train_pipelined(tmp_path / "cut", total=100, resume=True)
    assert resumed_summary == full_summary
    assert torch.equal(actions_of(resumed), actions_of(full))
    assert full_summary["frames"] == 100 and full.updates == 3 * 4  # updates after the 30 random frames


@pytest.mark.parametrize("collection, env", [("pipelined", "instance"), ("sync", "factory")])
def test_collection_and_env_kind_must_match(tmp_path, collection, env):
    plant = ScalarTVEnv(batch_size=2, seed=0)
    agent = DDPGAgent(torch.Size([1]), plant.action_spec_unbatched, AGENT)
    given = plant if env == "instance" else functools.partial(ScalarTVEnv, batch_size=2)
    with pytest.raises(ValueError, match=f"collection='{collection}'"):
        DDPGTrainer(given, agent, make_replay_buffer(BUFFER, 4), TrainConfig(collection=collection), tmp_path)


def test_unknown_collection_is_rejected():
    with pytest.raises(ValueError, match="collection='async'"):
        TrainConfig(collection="async")


@pytest.mark.parametrize("first, then", [("sync", "pipelined"), ("pipelined", "sync")])
def test_resuming_under_the_other_collection_names_both(tmp_path, first, then):
    env_fn = functools.partial(ScalarTVEnv, batch_size=2, seed=0, max_steps=15)

    def run(collection, resume):
        cfg = TrainConfig(
            total_frames=40 if not resume else 80,
            frames_per_batch=20,
            init_random_frames=20,
            updates_per_batch=1,
            checkpoint_every=0,
            progress=False,
            collection=collection,
        )
        return train_agent(
            env_fn if collection == "pipelined" else env_fn(), AGENT, BUFFER, cfg, tmp_path, resume=resume
        )

    run(first, resume=False)
    with pytest.raises(ValueError, match=f"collection='{then}'.*written with collection='{first}'"):
        run(then, resume=True)


def test_a_finished_run_resumed_reports_its_dropped_transitions(tmp_path):
    _, summary = train(tmp_path, total=40)
    state = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=False)
    state["dropped"] = 5  # as if 5 non-finite transitions had been masked
    torch.save(state, tmp_path / "checkpoints" / "last.pt")
    _, again = train(tmp_path, total=40, resume=True)
    assert again["dropped"] == 5 and again["frames"] == summary["frames"]


def test_a_resumed_run_drops_the_curve_rows_logged_after_the_checkpoint(tmp_path):
    from torchrl.record.loggers import CSVLogger

    def run(total, resume):
        seed_everything(0)
        cfg = TrainConfig(
            total_frames=total,
            frames_per_batch=20,
            init_random_frames=20,
            updates_per_batch=1,
            checkpoint_every=0,
            progress=False,
        )
        logger = CSVLogger(exp_name="curves", log_dir=str(tmp_path))
        train_agent(
            ScalarTVEnv(batch_size=2, seed=0, max_steps=15), AGENT, BUFFER, cfg, tmp_path, logger=logger, resume=resume
        )

    run(40, resume=False)
    curve = tmp_path / "curves" / "scalars" / "train_reward.csv"
    with curve.open("a") as f:
        f.write("60,-1.0\n")  # logged by a run killed after 60 frames, after its checkpoint at 40
    run(80, resume=True)
    steps = [int(row.split(",")[0]) for row in curve.read_text().splitlines()]
    assert steps == [20, 40, 60, 80]


def test_resume_without_a_checkpoint_names_the_path(tmp_path):
    from esdrl.training.checkpoint import CheckpointError

    with pytest.raises(CheckpointError, match=str(tmp_path / "checkpoints" / "last.pt")):
        train(tmp_path, total=40, resume=True)


def test_resume_under_other_settings_is_refused_naming_the_keys(tmp_path):
    seed_everything(0)

    def run(total, lr, resume):
        env = ScalarTVEnv(batch_size=2, seed=0, max_steps=15)
        cfg = TrainConfig(
            total_frames=total,
            frames_per_batch=20,
            init_random_frames=20,
            updates_per_batch=1,
            checkpoint_every=20,
            progress=False,
        )
        config = {"agent": {"actor_lr": lr}, "experiment": {"train": {"total_frames": total}}}
        return train_agent(env, AGENT, BUFFER, cfg, tmp_path, resume=resume, run_config=config)

    run(40, 1e-3, False)
    run(60, 1e-3, True)  # total_frames may change
    with pytest.raises(ValueError, match=r"agent.actor_lr: 0.001 -> 0.5"):
        run(80, 0.5, True)


def test_every_checkpoint_write_is_logged_with_the_run_label(tmp_path, caplog):
    import logging

    seed_everything(0)
    env = ScalarTVEnv(batch_size=2, seed=0, max_steps=15)
    cfg = TrainConfig(
        total_frames=40,
        frames_per_batch=20,
        init_random_frames=20,
        updates_per_batch=1,
        checkpoint_every=20,
        progress=False,
    )
    with caplog.at_level(logging.INFO, logger="esdrl.training.trainer"):
        train_agent(env, AGENT, BUFFER, cfg, tmp_path, label="DDPG seed 7")
    lines = [r.getMessage() for r in caplog.records if "checkpoint at" in r.getMessage()]
    assert lines == [
        f"DDPG seed 7: checkpoint at {n} frames written to {tmp_path / 'checkpoints' / 'last.pt'}" for n in (20, 40)
    ]


class CtrlC:
    """Sends this process SIGINT (what Ctrl-C does) during batch ``at``."""

    name = "ctrl_c"

    def __init__(self, at):
        self.at, self.batches = at, 0

    def on_batch(self, trainer, data):
        self.batches += 1
        if self.batches == self.at:
            import os
            import signal

            os.kill(os.getpid(), signal.SIGINT)

    def state_dict(self):
        return {"batches": self.batches}

    def load_state_dict(self, state):
        self.batches = state["batches"]


def test_ctrl_c_checkpoints_the_batch_it_lands_in_and_the_resumed_run_is_exact(tmp_path):
    from esdrl.training.trainer import TrainingInterrupted

    full, full_summary = train(tmp_path / "full", total=100, checkpoint_every=1000, hooks=[CtrlC(at=99)])
    with pytest.raises(TrainingInterrupted) as err:
        train(tmp_path / "cut", total=100, checkpoint_every=1000, hooks=[CtrlC(at=2)])
    assert err.value.frames == 40 and err.value.checkpoint_path.exists()  # no scheduled checkpoint before 1000
    resumed, resumed_summary = train(
        tmp_path / "cut", total=100, resume=True, checkpoint_every=1000, hooks=[CtrlC(at=99)]
    )
    assert resumed_summary == full_summary and resumed.updates == full.updates
    x = torch.linspace(-1, 1, 7)[:, None]
    assert torch.equal(
        full.actor(TensorDict({"observation": x}, [7]))["action"],
        resumed.actor(TensorDict({"observation": x}, [7]))["action"],
    )


def test_a_finished_gym_run_resumes_to_more_frames_as_if_never_stopped(tmp_path):
    """The checkpoint written after the last batch holds the live envs' state (the collector keeps them open)."""
    from esdrl.harness.build import with_transforms
    from esdrl.plants.gym_plant import GymPlant

    def pendulum():
        return with_transforms(GymPlant("Pendulum-v1", batch_size=2, seed=0))

    full, full_summary = train(tmp_path / "full", 100, make_env=pendulum)
    # finished at 60 (not a multiple of checkpoint_every: the final save)
    train(tmp_path / "cut", 60, make_env=pendulum)
    resumed, resumed_summary = train(tmp_path / "cut", 100, resume=True, make_env=pendulum)
    assert resumed_summary == full_summary
    x = TensorDict({"observation": torch.linspace(-1, 1, 15).reshape(5, 3)}, [5])
    assert torch.equal(full.actor(x.clone())["action"], resumed.actor(x.clone())["action"])

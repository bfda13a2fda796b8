from tensordict import TensorDict

from esdrl.training import checkpoint
from esdrl.training.monitor import HeldOutEvaluation


class FakeAgent:
    def __init__(self):
        self.version = 0

    def state_dict(self):
        return {"version": self.version}


class Trainer:
    """The attributes a hook reads: frames (after the batch), wall time, the agent, the logger."""

    def __init__(self):
        self.frames, self.wall_time, self.agent, self.logger = 0, 0.0, FakeAgent(), None


def test_evaluates_every_n_frames_keeps_the_best_and_writes_the_curve(tmp_path):
    scores = iter([0.2, 0.6, 0.4, 0.6])
    hook = HeldOutEvaluation(lambda agent: {"success_rate": next(scores)}, every=100, out_dir=tmp_path)
    trainer, batch = Trainer(), TensorDict({}, [50])
    for step in range(1, 9):  # 8 batches of 50 frames: evaluations at 100, 200, 300, 400
        trainer.frames, trainer.wall_time = 50 * step, float(step)
        trainer.agent.version = step
        hook.on_batch(trainer, batch)
    assert [r["frames"] for r in hook.rows] == [100, 200, 300, 400]
    best = checkpoint.load(hook.best_path)
    assert best["score"] == 0.6 and best["frames"] == 200 and best["agent"] == {"version": 4}  # ties keep the first
    assert (tmp_path / "heldout.csv").read_text().splitlines()[0] == "frames,wall_time_s,success_rate"
    assert (tmp_path / "heldout.png").exists()
    resumed = HeldOutEvaluation(lambda agent: {"success_rate": 0.0}, every=100, out_dir=tmp_path)
    resumed.load_state_dict(hook.state_dict())
    assert resumed.rows == hook.rows and resumed.best == 0.6

"""Jobs side by side in forked processes: results in the jobs' order, errors raised in the parent."""

import os

import pytest
import torch

from esdrl.parallel import run_side_by_side, usable_cpus, worker_count


def _job(x, scale):
    return os.getpid(), x * scale, torch.get_num_threads()


def _fails(x):
    raise ValueError(f"job {x} failed")


def test_results_come_back_in_the_order_of_the_jobs_from_other_processes():
    done = []
    out = run_side_by_side(_job, {"b": (2, 10), "a": (1, 10), "c": (3, 10)}, 2, threads=1, on_done=done.append)
    assert list(out) == ["b", "a", "c"] and [v[1] for v in out.values()] == [20, 10, 30]
    assert all(pid != os.getpid() for pid, _, _ in out.values()) and {v[2] for v in out.values()} == {1}
    assert sorted(done) == ["a", "b", "c"]


def test_a_failing_job_raises_in_the_parent():
    with pytest.raises(ValueError, match="job 1 failed"):
        run_side_by_side(_fails, {0: (1,)}, 1)


def test_worker_count_is_capped_by_the_jobs_and_defaults_to_the_usable_cpus():
    assert worker_count(4, 2) == 2 and worker_count(1, 5) == 1
    assert worker_count(0, 100) == usable_cpus() >= 1

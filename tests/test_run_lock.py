"""One run per run folder: a second live run is refused naming the folder and the owner; a stale lock is taken over."""

import subprocess
import sys

import pytest

from esdrl.run_lock import LOCK_NAME, RunFolderInUse, run_folder_lock


def test_the_lock_is_held_inside_and_released_after(tmp_path):
    with run_folder_lock(tmp_path) as lock:
        assert lock.exists() and lock.read_text().split()[0].isdigit()
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_second_run_into_a_folder_a_live_process_holds_is_refused(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (tmp_path / LOCK_NAME).write_text(f"{holder.pid} \n")
        with pytest.raises(RunFolderInUse, match=rf"hydra.run.dir='{tmp_path}' is in use by process {holder.pid}"):
            with run_folder_lock(tmp_path):
                pass
        assert (tmp_path / LOCK_NAME).exists()  # the holder's lock is left alone
    finally:
        holder.kill()
        holder.wait()


def test_a_stale_lock_of_a_dead_process_is_taken_over(tmp_path, caplog):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / LOCK_NAME).write_text(f"{dead.pid} \n")
    with caplog.at_level("WARNING"), run_folder_lock(tmp_path):
        pass
    assert "stale lock" in caplog.text and not (tmp_path / LOCK_NAME).exists()


def test_a_lock_released_inside_a_failing_run_is_still_removed(tmp_path):
    with pytest.raises(RuntimeError), run_folder_lock(tmp_path):
        raise RuntimeError("the study failed")
    assert not (tmp_path / LOCK_NAME).exists()

import os
import subprocess
import sys

import pytest


def run_child(code: str, **env) -> str:
    """``code``'s output in a fresh Python whose numba settings come from ``env`` only."""
    clean = {k: v for k, v in os.environ.items() if k not in ("NUMBA_NUM_THREADS", "NUMBA_CACHE_DIR")}
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        env={**clean, "OMP_NUM_THREADS": "1", **env},
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_fresh_job_takes_torch_and_numba_threads_from_the_config(tmp_path):
    code = (
        "from esdrl.job import prepare_process; prepare_process(2)\n"
        "import numba, torch, os; print(torch.get_num_threads(), numba.get_num_threads(),"
        " os.environ['NUMBA_CACHE_DIR'])"
    )
    out = run_child(code, XDG_CACHE_HOME=str(tmp_path))
    torch_threads, numba_threads, cache = out.split()
    assert (int(torch_threads), int(numba_threads)) == (2, 2)
    assert cache == str(tmp_path / "esdrl" / "numba")


def test_a_process_that_imported_numba_already_gets_its_threads_set():
    code = "import numba\nfrom esdrl.job import prepare_process; prepare_process(1)\nprint(numba.get_num_threads())"
    assert run_child(code) == "1"


def test_a_numba_cache_dir_the_user_set_is_kept(tmp_path):
    code = "from esdrl.job import prepare_process; prepare_process(1); import os; print(os.environ['NUMBA_CACHE_DIR'])"
    assert run_child(code, NUMBA_CACHE_DIR=str(tmp_path)) == str(tmp_path)


def test_threads_below_one_are_refused():
    from esdrl.job import prepare_process

    with pytest.raises(ValueError, match=r"threads=0 is invalid; allowed: an integer ≥ 1"):
        prepare_process(0)

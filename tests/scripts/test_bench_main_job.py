"""The main-job benchmark's memory count: proportional set sizes of a process tree, which forked workers share."""

import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

from bench_main_job import pss_bytes, tree_memory_bytes  # noqa: E402


def test_a_tree_counts_its_children_once_each():
    child = subprocess.Popen([sys.executable, "-c", "import time; x = bytearray(64 << 20); time.sleep(20)"])
    try:
        import time

        time.sleep(1.0)
        alone, child_pss = pss_bytes(os.getpid()), pss_bytes(child.pid)
        assert alone > 0 and child_pss > 60 << 20  # the child's 64 MiB are its own
        assert tree_memory_bytes(os.getpid()) >= alone + child_pss - (8 << 20)
    finally:
        child.kill()
        child.wait()

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(sys.executable).parent / "esdrl"


@pytest.mark.skipif(not SCRIPT.exists(), reason="the esdrl console script is not installed beside this Python")
def test_the_console_script_finds_the_configs_from_any_folder(tmp_path):
    """The README's command (the console script of the editable install), run outside the project folder."""
    out = subprocess.run([str(SCRIPT), "--cfg", "job", "experiment=fetch_train"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "name: fetch_train" in out.stdout

"""Importing the FetchPush plant prints no Adroit notice; other notices are kept."""

import subprocess
import sys

from esdrl.plants.fetch.notices import drop_adroit_notice


def test_importing_the_plant_prints_no_adroit_notice():
    done = subprocess.run(
        [sys.executable, "-c", "import esdrl.plants.fetch.env"], capture_output=True, text=True, check=True
    )
    assert "AdroitHand" not in done.stderr


def test_only_the_adroit_notice_is_dropped():
    from farama_notifications import notifications

    versions = notifications.setdefault("gymnasium_robotics", {})
    versions["9.9.8"], versions["9.9.9"] = "AdroitHand rewards changed", "something else"
    try:
        drop_adroit_notice()
        assert "9.9.8" not in versions and versions["9.9.9"] == "something else"
    finally:
        versions.pop("9.9.9", None)

"""gymnasium-robotics prints, at every import, a notice that its Adroit hand tasks' rewards changed in 1.2.1 — into
every log, every pipelined worker's stderr and every bench table, though no Adroit task is used here. Only that
notice is dropped (from ``farama_notifications``, before gymnasium-robotics reads it); any other one still prints."""

from __future__ import annotations

ADROIT_NOTICE_START = "AdroitHand"


def drop_adroit_notice() -> None:
    try:
        from farama_notifications import notifications
    except ImportError:
        return
    versions = notifications.get("gymnasium_robotics", {})
    for version in [v for v, text in versions.items() if str(text).startswith(ADROIT_NOTICE_START)]:
        del versions[version]

"""Bars that suit the output: whole periodic lines when it is not a terminal, log records never glued onto a bar."""

import io
import logging

from esdrl import progress


def test_off_a_terminal_a_bar_writes_a_few_whole_lines_not_every_redraw(monkeypatch):
    err = io.StringIO()  # not a terminal
    monkeypatch.setattr(progress.sys, "stderr", err)
    for _ in progress.trange(100_000, desc="work"):
        pass
    lines = err.getvalue().splitlines()
    assert 1 <= len(lines) <= 3 and "\r" not in err.getvalue()
    assert lines[-1].startswith("work: 100%") and "100000/100000" in lines[-1]


def test_log_records_are_written_around_a_live_bar(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(progress.sys, "stderr", err)
    logger, console = logging.getLogger("esdrl.test_progress"), logging.StreamHandler(err)  # a console handler
    logging.root.addHandler(console)
    try:
        with progress.bars_and_logs():
            bar = progress.tqdm(total=2, desc="bar", file=err, mininterval=0)
            bar.update(1)
            logger.warning("a record")
            bar.update(1)
            bar.close()
    finally:
        logging.root.removeHandler(console)
    assert any(line.strip() == "a record" for line in err.getvalue().replace("\r", "\n").splitlines())

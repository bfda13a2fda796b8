"""The main job (``esdrl`` with no arguments): every study of the paper in order, from the shipped actors, then one
report — each claim of the paper with its measured value (mean ± 95 % CI) and whether it holds here.

Each study is composed exactly as ``esdrl experiment=<study>`` would compose it (plus the root switches of this run
and ``experiment.overrides.<study>``), all of them are validated and checked (:func:`esdrl.experiments.preflight`)
before the first one starts, and each runs into ``<run dir>/<study>``. Writes ``report.md``
(:mod:`esdrl.harness.report`), ``metrics.json`` (every study's results and the claims) and ``timings.json``
(wall time per study and of the whole job, also printed at the end, with the report's path as the last line).
The studies run side by side in ``experiment.workers`` processes (default: one per usable CPU).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from omegaconf import DictConfig

from esdrl.config import Settings, validate
from esdrl.config.studies import STUDIES
from esdrl.harness.claims import judge_all
from esdrl.harness.composition import (
    overrides_from_defaults,
    refuse_root_study_overrides,
    study_config,
)
from esdrl.harness.figures import plot_training_curves
from esdrl.harness.metrics import write_metrics
from esdrl.harness.report import write_report
from esdrl.harness.study_log import log_study
from esdrl.parallel import run_side_by_side, worker_count
from esdrl.provenance import MANIFEST, cpu_model, git_commit, git_dirty
from esdrl.training.curves import shipped_curves
from esdrl.training.policies import shipped_path

log = logging.getLogger(__name__)


def run_study(name: str, study: DictConfig, run_dir: Path, typed: Settings) -> tuple[dict, float]:
    """Study ``name`` into ``<run_dir>/<name>``: its results and its wall time [s]."""
    start = time.perf_counter()
    out = run_dir / name
    out.mkdir(parents=True, exist_ok=True)
    return STUDIES[name].run(study, out, typed), time.perf_counter() - start


def run_studies(studies: dict, typed: dict, run_dir: Path, workers: int = 0) -> tuple[dict, dict]:
    """Every study, its results and wall time, in the order of ``studies``: in up to ``workers`` forked processes
    side by side (0: one per usable CPU; 1: one after another in this process). Every study seeds itself and runs
    from its own config, so its results do not depend on which process ran it or what ran beside it (the report is
    the same byte for byte, tested); studies that spread their own work over processes (the FetchPush rollouts)
    fill the cores the others leave idle."""
    count = worker_count(workers, len(studies))
    if count <= 1:
        done = {}
        for i, (name, study) in enumerate(studies.items()):
            log.info("paper: %s (%d of %d)", name, i + 1, len(studies))
            done[name] = run_study(name, study, run_dir, typed[name])
    else:
        log.info("paper: %d studies in %d processes", len(studies), count)
        finished = []

        def report_done(name: str) -> None:
            finished.append(name)
            log.info("paper: %s done (%d of %d)", name, len(finished), len(studies))

        done = run_side_by_side(
            run_study, {n: (n, s, run_dir, typed[n]) for n, s in studies.items()}, count, on_done=report_done
        )
    return {n: r for n, (r, _) in done.items()}, {n: t for n, (_, t) in done.items()}


def shipped_folders(studies: dict) -> dict[str, Path]:
    """Per study that runs a shipped actor (not one it retrains), the folder of that actor and its manifest."""
    folders = {}
    for name, study in studies.items():
        exp = study.experiment
        path = exp.get("actor") or exp.get("actors")
        if path is None or exp.get("retrain", False):
            continue
        folder = shipped_path(path)
        folder = folder if folder.is_dir() else folder.parent
        if (folder / MANIFEST).exists():
            folders[name] = folder
    return folders


def shipped_recipes(folders: dict[str, Path]) -> dict:
    """Per shipped actor folder, the agent and buffer settings it was trained with (its manifest's ``config``)."""
    recipes = {}
    for name, folder in folders.items():
        config = json.loads((folder / MANIFEST).read_text()).get("config", {})
        recipes[name] = {"agent": config.get("agent", {}), "buffer": config.get("buffer", {})}
    return recipes


def training_curves(folders: dict[str, Path], run_dir: Path) -> dict:
    """``figures/training_curves.png`` in ``run_dir`` from the curves shipped beside the actors
    (:mod:`esdrl.training.curves`); returns the figure's path relative to ``run_dir`` (``None`` if no folder has
    one), the studies drawn and those whose actor folder holds none."""
    curves = {name: shipped_curves(folder) for name, folder in folders.items()}
    drawn = {name: c for name, c in curves.items() if c}
    figure = None
    if drawn:
        caption = "Training curves of the shipped actors (checkpoints/*/curve*.csv): per batch of collected steps."
        plot_training_curves(drawn, Path(run_dir) / "figures" / "training_curves.png", caption)
        figure = "figures/training_curves.png"
    return {"figure": figure, "drawn": sorted(drawn), "missing": sorted(set(curves) - set(drawn))}


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Compose, check, then run every study of ``experiment.studies``; write the report, metrics and timings."""
    changed = overrides_from_defaults(cfg)  # composed once: for the refusal and for the report's header
    refuse_root_study_overrides(changed, list(settings.experiment.studies))
    studies = {name: study_config(cfg, name) for name in settings.experiment.studies}
    typed = {}
    for name, study in studies.items():  # every study's config and objects, before any of them starts
        typed[name] = validate(study)
        STUDIES[name].preflight(study, typed[name])
    start = time.perf_counter()
    results, timings = run_studies(studies, typed, Path(run_dir), int(settings.experiment.workers))
    timings["total"] = time.perf_counter() - start
    for name, result in results.items():  # with logging=wandb: one run per study, grouped under this job
        log_study(studies[name], Path(run_dir) / name, name, result, group=f"paper/{Path(run_dir).name}")
    rows = judge_all(results)
    header = {
        "commit": git_commit(),
        "dirty": git_dirty(),
        "cpu": cpu_model(),
        "threads": int(settings.threads),
        "overrides": changed,
    }
    folders = shipped_folders(studies)
    recipes = shipped_recipes(folders)
    curves = training_curves(folders, Path(run_dir))
    report = write_report(run_dir, rows, results, header, recipes, curves)
    write_metrics(
        Path(run_dir) / "metrics.json",
        {
            "experiment": "paper",
            **header,
            "claims": rows,
            "studies": results,
            "shipped_recipes": recipes,
            "training_curves": curves,
        },
    )
    (Path(run_dir) / "timings.json").write_text(json.dumps(timings, indent=2))
    for name, seconds in timings.items():
        print(f"esdrl: {name:<20s} {seconds:7.1f} s")
    return {"experiment": "paper", "claims": rows, "timings": timings, "report": str(report)}

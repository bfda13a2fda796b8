"""Command line: ``esdrl [overrides]`` (Hydra) runs the experiment that ``experiment.name`` names.

Examples::

    esdrl                                    # the whole paper: every study, then report.md
    esdrl experiment=scalar_tv               # Fig. 1 alone
    esdrl experiment=scalar_tv experiment.seeds=[0,1]        # fewer seeds
    esdrl -m experiment=scalar_tv 'experiment.f_values=[0.05],[5.0]' 'experiment.seeds=[0],[1],[2]'   # 6 jobs
    esdrl -m hydra/launcher=esdrl_slurm ...  # the same sweep on a Slurm cluster (conf/hydra/launcher/)
    esdrl logging=wandb                      # wandb, offline

A multirun (``-m``) runs its jobs in parallel through joblib (``hydra/launcher=esdrl_joblib``) when the ``sweep``
extra is installed and no launcher is named, else one after another (Hydra's basic launcher). Its job folders
are ``<job number>_<hash of the job's overrides>`` (:func:`short_hash`); each job's overrides are in its
``.hydra/overrides.yaml``. ``esdrl-aggregate <sweep dir>`` tabulates the jobs' metrics.

Only Hydra and the config schemas are imported here: a study's modules (torch, TorchRL, its plant) are imported
when it runs, so ``esdrl --help``, ``--cfg job`` and each sweep job's start-up do not pay for the others.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from esdrl.config import CONF_DIR, GROUPS, register_configs, validate
from esdrl.config.studies import study
from esdrl.errors import UserError
from esdrl.harness.study_log import log_study
from esdrl.job import prepare_process
from esdrl.progress import bars_and_logs
from esdrl.run_lock import run_folder_lock

log = logging.getLogger("esdrl")

HASH_CHARS = 8


def short_hash(text: str) -> str:
    """The first ``HASH_CHARS`` hex digits of SHA-1(``text``): names a job folder by its overrides in a fixed
    length (the overrides themselves can pass the file system's 255-byte name limit)."""
    return hashlib.sha1(str(text).encode()).hexdigest()[:HASH_CHARS]


OmegaConf.register_new_resolver("neg", lambda x: -float(x), replace=True)
OmegaConf.register_new_resolver("short_hash", short_hash, replace=True)
register_configs()


def run_experiment(cfg: DictConfig, run_dir: Path) -> dict:
    """Validate ``cfg`` and run its experiment into ``run_dir`` with the typed configs validation returned, holding
    the run folder's lock (:mod:`esdrl.run_lock`: one run per folder)."""
    settings = validate(cfg)
    if cfg.resume and not trains(cfg):
        log.warning(
            "resume=true: experiment=%s trains nothing, so there is nothing to resume; it runs from the "
            "start (only training studies, or experiment.retrain=true, resume from a checkpoint)",
            cfg.experiment.name,
        )
    prepare_process(cfg.threads)
    run = study(cfg.experiment.name).run
    with run_folder_lock(run_dir), bars_and_logs():
        result = run(cfg, run_dir, settings)
        log_study(cfg, run_dir, str(cfg.experiment.name), result, group=f"{cfg.experiment.name}/{run_dir.name}")
        return result


TRAINING_STUDIES = ("lebt_train", "fetch_train", "paper")
"""Studies that always train (the main job hands ``resume`` to its studies, some of which may)."""


def trains(cfg: DictConfig) -> bool:
    """Whether the run trains an agent (and so has a checkpoint that ``resume=true`` can continue from)."""
    return cfg.experiment.name in TRAINING_STUDIES or bool(cfg.experiment.get("retrain", False))


PARALLEL_LAUNCHER = "hydra/launcher=esdrl_joblib"


def with_default_launcher(args: list[str]) -> list[str]:
    """``args`` plus :data:`PARALLEL_LAUNCHER` for a multirun that names no launcher, where the joblib plugin is
    installed (a default in ``conf/config.yaml`` would break every run without the optional plugin)."""
    multirun = any(a in ("-m", "--multirun") for a in args)
    named = any(a.startswith(("hydra/launcher=", "override hydra/launcher=")) for a in args)
    if multirun and not named and joblib_launcher_installed():
        return [*args, PARALLEL_LAUNCHER]
    return list(args)


def joblib_launcher_installed() -> bool:
    """Whether Hydra's joblib launcher plugin can be imported (without the ``sweep`` extra there is not even the
    ``hydra_plugins`` namespace, and ``find_spec`` of a submodule raises instead of answering)."""
    try:
        return importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") is not None
    except ModuleNotFoundError:
        return False


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def hydra_main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        result = run_experiment(cfg, run_dir)
    except UserError as err:  # a bad key or value, a missing or damaged file: its message says what to change
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        print(f"esdrl: error: {err}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt as err:  # Ctrl-C: a training study checkpointed first (TrainingInterrupted)
        where = f" ({err})" if str(err) else ""
        print(f"esdrl: interrupted{where}; resume with: {resume_command(run_dir)}", file=sys.stderr)
        sys.exit(130)
    log.info("results in %s", run_dir)
    hydra_cfg = HydraConfig.get()
    if hydra_cfg.mode == RunMode.MULTIRUN:  # one line per job: the sweep's table is esdrl-aggregate's
        overrides = " ".join(hydra_cfg.overrides.task) or "defaults"
        print(f"esdrl: job {hydra_cfg.job.num} ({overrides}) done; results in {run_dir}")
        return
    print(f"esdrl: {cfg.experiment.name} done; results in {run_dir}")
    if "metrics" in result:
        print(OmegaConf.to_yaml(OmegaConf.create(result["metrics"])))
    if "report" in result:  # the main job: the report's path is the last line
        print(result["report"])


def resume_command(run_dir: Path) -> str:
    """The command line that resumes this run in ``run_dir``: its overrides, the folder, ``resume=true``."""
    task = [o for o in HydraConfig.get().overrides.task if not o.startswith(("resume=", "hydra.run.dir="))]
    return " ".join(["esdrl", *task, f"hydra.run.dir={run_dir}", "resume=true"])


def task_overrides(args: list[str]) -> list[str]:
    """The overrides of ``args`` that say what a job is: not flags (``-m``, ``--cfg``), not the ``hydra`` ones, which
    choose where and how it runs."""
    return [a for a in args if not a.startswith("-") and not a.removeprefix("override ").startswith("hydra")]


def sweep_jobs(args: list[str]) -> list[list[str]]:
    """The override lists of the jobs a multirun ``args`` expands to (Hydra's basic sweeper's expansion, without
    the ``hydra`` overrides, which choose where and how the jobs run rather than what they are)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(task_overrides(args))
    return [job for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]


def check_sweep(args: list[str]) -> None:
    """Before a multirun's first job starts: compose and validate every job's config, so that a bad value in the
    last job fails now, in one line naming the job and the key, not after the others ran (exit code 2)."""
    from hydra import compose, initialize_config_dir

    jobs = sweep_jobs(args)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for number, job in enumerate(jobs):
            try:
                validate(compose(config_name="config", overrides=job))
            except Exception as err:  # a composition error (Hydra's) or a ConfigError: name the job and stop
                message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
                print(f"esdrl: error: sweep job {number} ({' '.join(job) or 'defaults'}): {message}", file=sys.stderr)
                sys.exit(2)
    log.info("sweep: all %d jobs' configs are valid", len(jobs))


def composition_message(err: Exception, overrides: list[str]) -> str:
    """Hydra's composition error as one line: what it says without its stack-trace and ``+key`` hints (this project
    refuses keys no schema has), and, for a key the main job does not have, how to set it on its studies."""
    lines, cause = [], err
    while cause is not None:  # Hydra's exception, then the OmegaConf error under it (which names the key)
        lines += [line.strip() for line in str(cause).splitlines() if line.strip()]
        cause = cause.__cause__
    if any(line.startswith("Available options in") for line in lines):  # a config choice that does not exist
        head = next(line for line in lines if "Could not find" in line)
        options = [
            line
            for line in lines[lines.index(next(x for x in lines if x.startswith("Available options"))) + 1 :]
            if not line.startswith(("Config search path", "provider=")) and not line.endswith("_schema")
        ]
        head = head.removeprefix("In 'config': ")
        return f"{head}; allowed: {', '.join(options)}"
    skip = (
        "To append",
        "Set the environment",
        "full_key:",
        "object_type=",
        "reference_type=",
        "provider=",
        "Config search path",
    )
    kept = list(dict.fromkeys(line for line in lines if not line.startswith(skip)))
    message = "; ".join(kept) or type(err).__name__
    missing = next(
        (line for line in lines if line.startswith("Key '") and "not in 'PaperExperimentConf'" in line), None
    )
    if missing:
        key = missing.split("'")[1]
        given = next((o for o in overrides if o.startswith(f"experiment.{key}=")), f"experiment.{key}=...")
        message += (
            f'; allowed: set it for one study of the main job, e.g. "experiment.overrides.scalar_tv='
            f"['{given}']\", or run that study alone (esdrl experiment=scalar_tv {given})"
        )
    return message


def check_composes(args: list[str]) -> None:
    """A single run's overrides compose (types, choices, known keys), else one line and exit code 2 before Hydra
    starts the job — where Hydra itself would print a multi-line report and exit 1."""
    from hydra import compose, initialize_config_dir

    overrides = task_overrides(args)
    schema = next((o for o in overrides if "=" in o and o.split("=", 1)[1].endswith("_schema")), None)
    if schema:  # a group's typed schema is composed under its presets, never chosen on its own
        group, choice = schema.lstrip("+~").split("=", 1)
        print(
            f"esdrl: error: {group}={choice} is invalid: it is the schema of the {group} presets, not one of them; "
            f"allowed: a preset of conf/{group}/ (esdrl --help lists them)",
            file=sys.stderr,
        )
        sys.exit(2)
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name="config", overrides=overrides)
    except Exception as err:  # Hydra's composition errors (unknown keys, bad types, missing config choices)
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        print(f"esdrl: error: {composition_message(err, overrides)}", file=sys.stderr)
        sys.exit(2)
    if cfg.experiment.name == "paper":  # the main job: a root override of a study's own group would be dropped
        from esdrl.harness.composition import refuse_root_study_overrides

        try:
            refuse_root_study_overrides(overrides, list(cfg.experiment.studies))
        except UserError as err:
            print(f"esdrl: error: {err}", file=sys.stderr)
            sys.exit(2)


def help_text() -> str:
    """``esdrl --help``: how to call it and every preset of every group (the ``conf/<group>/*.yaml`` files; the
    schemas they extend are not presets and are not listed). ``--hydra-help`` keeps Hydra's own."""
    lines = [
        "esdrl: robust control of time-varying systems by DDPG and bounded extremum seeking",
        "",
        "usage: esdrl [group=preset ...] [key=value ...]     the main job (every study, report.md) by default",
        "       esdrl experiment=<study> [key=value ...]      one study",
        "       esdrl -m key=v1,v2 ...                        a sweep (then esdrl-aggregate <sweep dir>)",
        "       esdrl [overrides] --cfg job                   the composed config, every key and its value",
        "",
        "== Groups and their presets (group=preset) ==",
    ]
    for group in GROUPS:
        presets = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
        lines.append(f"{group}: {', '.join(presets)}")
    lines += ["", "Hydra's own help: esdrl --hydra-help"]
    return "\n".join(lines)


def main() -> None:
    """The ``esdrl`` console script."""
    args = sys.argv[1:]
    if any(a in ("--help", "-h") for a in args):
        print(help_text())
        return
    informational = any(a.startswith(("--cfg", "--help", "-h", "--info", "--shell-completion", "-sc")) for a in args)
    if any(a in ("-m", "--multirun") for a in args) and not informational:
        check_sweep(args)
    elif not informational:
        check_composes(args)
    sys.argv[1:] = with_default_launcher(args)
    if any(a.startswith(("--shell-completion", "-sc")) for a in args):
        completion_without_schemas()
        return
    hydra_main()


def completion_without_schemas() -> None:
    """Hydra's shell completion with the ``*_schema`` entries left out: they are what the presets extend, not
    presets one can choose."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        hydra_main()
    text = out.getvalue()
    if "query=" not in " ".join(sys.argv[1:]):  # the install script: as Hydra writes it
        print(text, end="")
        return
    kept = [w for w in text.split() if not w.split("=")[-1].endswith("_schema")]
    print(" ".join(kept) + text[len(text.rstrip()) :], end="")


if __name__ == "__main__":
    main()

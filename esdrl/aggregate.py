"""``esdrl-aggregate <sweep dir>``: one table of a multirun's results, grouped by its swept keys.

Every job folder of a sweep (``esdrl -m``, any launcher) holds ``.hydra/overrides.yaml`` and, once it finished,
``metrics.json``. The jobs are grouped by the overrides that differ between jobs, except the seed key(s) (by
default any key whose last part is ``seed`` or ``seeds``) and the keys Hydra leaves out of folder names
(``resume``, ``progress``, ``threads``); each numeric metric of a group gets the number of finite values n, the
mean and its 95 % confidence interval over the group's jobs (Student t, n − 1 degrees of freedom). A metric that a
study reports as ``{"mean": ..., ...}`` (its own summary over in-job seeds) contributes that mean.

Writes ``aggregate.csv`` and ``aggregate.md`` (and with ``--plot`` a figure of one metric against one swept key)
into the sweep folder or ``--out``. Jobs that failed — a job folder without a readable ``metrics.json``, or a job
of the sweep that has no folder — are listed in the Markdown file and on stdout, never silently dropped.
"""

from __future__ import annotations

import argparse
import csv
import fnmatch
import json
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from esdrl.stats import format_interval, mean_ci

SEED_NAMES = ("seed", "seeds")
NOT_GROUPED = ("resume", "progress", "threads")


@dataclass
class Job:
    """One job folder: its overrides (``key -> value`` as typed on the command line) and flat numeric metrics."""

    folder: Path
    overrides: dict[str, str]
    metrics: dict[str, float] | None
    error: str | None = None


def override_items(lines: list[str]) -> dict[str, str]:
    """``["a.b=1", "+c=x"]`` → ``{"a.b": "1", "c": "x"}`` (Hydra's ``+``/``++``/``~`` prefixes dropped)."""
    items = {}
    for line in lines:
        key, _, value = str(line).partition("=")
        items[key.lstrip("+~")] = value
    return items


def flat_metrics(node, prefix: str = "") -> dict[str, float]:
    """Numeric leaves of a ``metrics.json`` as ``{"a.b": value}``; a ``{"mean": ...}`` summary gives its mean;
    ``null`` (an undefined value) gives NaN; strings and lists are left out."""
    if isinstance(node, dict):
        if "mean" in node and not isinstance(node["mean"], (dict, list)):
            return flat_metrics(node["mean"], prefix)
        out: dict[str, float] = {}
        for key, value in node.items():
            out.update(flat_metrics(value, f"{prefix}.{key}" if prefix else str(key)))
        return out
    if node is None:
        return {prefix: math.nan}
    if isinstance(node, (bool, int, float)):
        return {prefix: float(node)}
    return {}


def read_job(folder: Path) -> Job:
    """The job in ``folder`` (which holds ``.hydra/overrides.yaml``); its metrics, or why there are none."""
    overrides = override_items(yaml.safe_load((folder / ".hydra" / "overrides.yaml").read_text()) or [])
    path = folder / "metrics.json"
    if not path.exists():
        return Job(folder, overrides, None, "no metrics.json (the job failed or has not finished)")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        return Job(folder, overrides, None, f"metrics.json is not valid JSON ({err})")
    return Job(folder, overrides, flat_metrics(data.get("metrics", data) if isinstance(data, dict) else data))


def find_jobs(sweep_dir: Path) -> list[Job]:
    """Every job folder under ``sweep_dir``, in folder-name order."""
    folders = sorted(p.parent.parent for p in sweep_dir.rglob("overrides.yaml") if p.parent.name == ".hydra")
    return [read_job(f) for f in folders]


def missing_jobs(sweep_dir: Path, jobs: list[Job]) -> list[dict[str, str]]:
    """The jobs that ``multirun.yaml`` (Hydra's basic sweeper) expands to but that have no folder."""
    path = sweep_dir / "multirun.yaml"
    if not path.exists():
        return []
    cfg = yaml.safe_load(path.read_text())
    if "basic_sweeper" not in str(cfg["hydra"]["sweeper"].get("_target_", "")):
        return []
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(list(cfg["hydra"]["overrides"]["task"]))
    expected = [override_items(job) for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]
    found = [job.overrides for job in jobs]
    return [job for job in expected if job not in found]


def grouping_keys(jobs: list[Job], seed_keys: tuple[str, ...] | None = None) -> tuple[list[str], list[str]]:
    """(keys to group by, seed keys): the override keys whose value differs between jobs, split into the seed
    keys (``seed_keys``, by default those named ``*.seed``/``*.seeds``) and the rest, minus :data:`NOT_GROUPED`."""
    keys = sorted({k for job in jobs for k in job.overrides})
    swept = [k for k in keys if len({job.overrides.get(k) for job in jobs}) > 1 and k not in NOT_GROUPED]
    is_seed = (lambda k: k in seed_keys) if seed_keys else (lambda k: k.rsplit(".", 1)[-1] in SEED_NAMES)
    return [k for k in swept if not is_seed(k)], [k for k in swept if is_seed(k)]


def aggregate(jobs: list[Job], keys: list[str], patterns: tuple[str, ...] = ("*",)) -> list[dict]:
    """One row per (group, metric) over the jobs with metrics: the group's key values, ``metric``, ``jobs``
    (the group's jobs with metrics), ``n``, ``mean``, ``ci95`` (half-width), ``low``, ``high``."""
    done = [job for job in jobs if job.metrics is not None]
    groups: dict[tuple, list[Job]] = {}
    for job in done:
        groups.setdefault(tuple(job.overrides.get(k, "") for k in keys), []).append(job)
    metrics = sorted({m for job in done for m in job.metrics if any(fnmatch.fnmatch(m, p) for p in patterns)})
    rows = []
    for values in sorted(groups, key=lambda vs: [sort_key(v) for v in vs]):
        members = groups[values]
        for metric in metrics:
            n, mean, ci = mean_ci([job.metrics.get(metric, math.nan) for job in members])
            rows.append(
                {
                    **dict(zip(keys, values)),
                    "metric": metric,
                    "jobs": len(members),
                    "n": n,
                    "mean": mean,
                    "ci95": ci,
                    "low": mean - ci,
                    "high": mean + ci,
                }
            )
    return rows


def sort_key(value: str):
    """Numbers by value, then other strings: ``0.5 < 2 < 10 < "abc"``."""
    try:
        return (0, float(value), "")
    except ValueError:
        return (1, 0.0, value)


def write_csv(rows: list[dict], keys: list[str], path: Path) -> Path:
    """The rows as CSV (empty cells for undefined values)."""
    columns = [*keys, "metric", "jobs", "n", "mean", "ci95", "low", "high"]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({c: "" if isinstance(row[c], float) and math.isnan(row[c]) else row[c] for c in columns})
    return path


def write_markdown(rows: list[dict], keys: list[str], failed: list[str], seed_keys: list[str], path: Path) -> Path:
    """The rows as a Markdown table (mean ± 95 % CI, n of jobs), then the failed jobs."""
    over = ", ".join(seed_keys) if seed_keys else "jobs"
    lines = [
        f"Mean ± 95 % CI over {over} (Student t); n: jobs with a finite value / the group's jobs with metrics.",
        "",
        "| " + " | ".join([*keys, "metric", "mean ± 95 % CI", "n"]) + " |",
        "|" + "---|" * (len(keys) + 3),
    ]
    for row in rows:
        cell = format_interval(row["mean"], row["ci95"])
        lines.append(
            "| " + " | ".join([*(row[k] for k in keys), row["metric"], cell, f"{row['n']}/{row['jobs']}"]) + " |"
        )
    lines += ["", f"Failed jobs: {len(failed)}"] + [f"- {line}" for line in failed]
    path.write_text("\n".join(lines) + "\n")
    return path


def plot(rows: list[dict], keys: list[str], metric: str, x_key: str, path: Path) -> Path:
    """``metric`` (mean with its 95 % CI as error bars) against ``x_key``, one line per value of the other keys."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if x_key not in keys:
        raise ValueError(f"--x={x_key!r} is invalid; allowed: one of the swept keys {keys}")
    chosen = [r for r in rows if r["metric"] == metric]
    if not chosen:
        raise ValueError(f"--plot={metric!r} is invalid; allowed: one of {sorted({r['metric'] for r in rows})}")
    others = [k for k in keys if k != x_key]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for label in sorted({tuple(r[k] for k in others) for r in chosen}):
        line = sorted((r for r in chosen if tuple(r[k] for k in others) == label), key=lambda r: sort_key(r[x_key]))
        xs = [r[x_key] for r in line]
        numeric = all(sort_key(x)[0] == 0 for x in xs)
        ax.errorbar(
            [float(x) for x in xs] if numeric else xs,
            [r["mean"] for r in line],
            yerr=[0.0 if math.isnan(r["ci95"]) else r["ci95"] for r in line],
            marker="o",
            capsize=3,
            label=", ".join(f"{k}={v}" for k, v in zip(others, label)) or None,
        )
    ax.set_xlabel(x_key)
    ax.set_ylabel(f"{metric} (mean ± 95 % CI)")
    if others:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    """The ``esdrl-aggregate`` command."""
    parser = argparse.ArgumentParser(prog="esdrl-aggregate", description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep_dir", type=Path, help="a multirun folder (hydra.sweep.dir)")
    parser.add_argument("--out", type=Path, help="where to write (default: the sweep folder)")
    parser.add_argument("--metric", action="append", help="glob of metrics to keep (repeatable; default all)")
    parser.add_argument("--seed-key", action="append", help="override key(s) averaged over (default *.seed(s))")
    parser.add_argument("--plot", help="metric to plot against --x")
    parser.add_argument("--x", help="swept key on the figure's x axis (default: the first grouping key)")
    args = parser.parse_args(argv)
    if not args.sweep_dir.is_dir():
        parser.error(f"sweep_dir={str(args.sweep_dir)!r} is invalid; allowed: an existing multirun folder")
    if (args.sweep_dir / ".hydra").is_dir() and not (args.sweep_dir / "multirun.yaml").exists():
        parser.error(
            f"sweep_dir={str(args.sweep_dir)!r} is invalid: it is one run's folder (it has .hydra/ and no "
            "multirun.yaml); allowed: the folder of a multirun (esdrl -m ...: its hydra.sweep.dir)"
        )
    jobs = find_jobs(args.sweep_dir)
    if not jobs:
        parser.error(f"sweep_dir={str(args.sweep_dir)!r} holds no job folder (no */.hydra/overrides.yaml)")
    keys, seed_keys = grouping_keys(jobs, tuple(args.seed_key) if args.seed_key else None)
    failed = [f"{job.folder.name}: {job.error}" for job in jobs if job.error]
    failed += [
        f"(no folder) {' '.join(f'{k}={v}' for k, v in job.items())}" for job in missing_jobs(args.sweep_dir, jobs)
    ]
    rows = aggregate(jobs, keys, tuple(args.metric or ["*"]))
    if args.metric and not rows:
        known = sorted({m for job in jobs if job.metrics for m in job.metrics})
        parser.error(
            f"--metric={args.metric} is invalid: no metric of the jobs matches; allowed: globs of "
            f"{known[:12]}{' ...' if len(known) > 12 else ''} (nothing was written)"
        )
    out = args.out or args.sweep_dir
    out.mkdir(parents=True, exist_ok=True)
    written = [
        write_csv(rows, keys, out / "aggregate.csv"),
        write_markdown(rows, keys, failed, seed_keys, out / "aggregate.md"),
    ]
    if args.plot:
        safe = args.plot.replace("/", "_")
        written.append(plot(rows, keys, args.plot, args.x or (keys[0] if keys else ""), out / f"aggregate_{safe}.png"))
    done = sum(job.metrics is not None for job in jobs)
    print(
        f"esdrl-aggregate: {done} jobs with metrics, {len(failed)} failed; grouped by {keys or 'nothing'}, "
        f"over {seed_keys or 'jobs'}"
    )
    for line in failed:
        print(f"  failed: {line}")
    for path in written:
        print(f"  wrote {path}")


if __name__ == "__main__":
    main()

import csv
import json
import math

import pytest
import yaml

from esdrl.aggregate import aggregate, find_jobs, flat_metrics, grouping_keys, main, missing_jobs

T_975_2 = 4.302652729749464  # Student t, 0.975 quantile, 2 degrees of freedom


def write_job(sweep, name, overrides, metrics=None):
    folder = sweep / name
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    if metrics is not None:
        (folder / "metrics.json").write_text(metrics if isinstance(metrics, str) else json.dumps(metrics))
    return folder


def write_multirun(sweep, task):
    hydra = {
        "sweeper": {"_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"},
        "overrides": {"task": task},
    }
    (sweep / "multirun.yaml").write_text(yaml.safe_dump({"hydra": hydra}))


def gain_sweep(tmp_path):
    """experiment.seeds=[0],[1],[2] x controller.es.k=5,15; job 5 (k=15, seed 2) never started, job 4 failed."""
    sweep = tmp_path / "sweep"
    values = {("5", 0): 1.0, ("5", 1): 2.0, ("5", 2): 3.0, ("15", 0): 10.0, ("15", 1): 14.0}
    num = 0
    for k in ("5", "15"):
        for seed in range(3):
            overrides = [
                "experiment=lebt_robustness",
                f"experiment.seeds=[{seed}]",
                f"controller.es.k={k}",  # as Hydra writes them
                "progress=False",
            ]
            if (k, seed) == ("15", 2):
                continue
            metrics = (
                None
                if (k, seed) == ("15", 1)
                else {
                    "experiment": "lebt_robustness",
                    "metrics": {
                        "es": {
                            "mean_reward": {"mean": values[k, seed], "std": None, "n": 1},
                            "solver_failures": {"mean": None, "std": None, "n": 0, "why": "no value"},
                        }
                    },
                }
            )
            write_job(sweep, f"{num}_x{num}", overrides, metrics)
            num += 1
    write_multirun(
        sweep, ["experiment=lebt_robustness", "experiment.seeds=[0],[1],[2]", "controller.es.k=5,15", "progress=false"]
    )
    return sweep


def test_flat_metrics_takes_summaries_means_and_leaves_out_text():
    data = {"a": {"mean": 0.5, "std": 0.1, "n": 3}, "b": {"c": 2, "d": None, "e": "text", "f": [1, 2]}, "ok": True}
    assert flat_metrics(data) == {"a": 0.5, "b.c": 2.0, "b.d": pytest.approx(math.nan, nan_ok=True), "ok": 1.0}


def test_jobs_group_by_the_swept_keys_other_than_the_seed(tmp_path):
    jobs = find_jobs(gain_sweep(tmp_path))
    assert len(jobs) == 5 and [j.error is None for j in jobs].count(False) == 1
    keys, seeds = grouping_keys(jobs)
    assert (keys, seeds) == (["controller.es.k"], ["experiment.seeds"])
    rows = {(r["controller.es.k"], r["metric"]): r for r in aggregate(jobs, keys)}
    low = rows["5", "es.mean_reward"]
    assert (low["jobs"], low["n"], low["mean"]) == (3, 3, 2.0)
    assert low["ci95"] == pytest.approx(T_975_2 / math.sqrt(3))
    high = rows["15", "es.mean_reward"]
    assert (high["jobs"], high["n"], high["mean"]) == (1, 1, 10.0) and math.isnan(high["ci95"])
    assert rows["5", "es.solver_failures"]["n"] == 0


def test_jobs_without_a_folder_are_found_from_the_sweep(tmp_path):
    sweep = gain_sweep(tmp_path)
    missing = missing_jobs(sweep, find_jobs(sweep))
    assert missing == [
        {"experiment": "lebt_robustness", "experiment.seeds": "[2]", "controller.es.k": "15", "progress": "False"}
    ]


def test_the_command_writes_csv_markdown_and_a_figure_and_lists_failed_jobs(tmp_path, capsys):
    sweep = gain_sweep(tmp_path)
    write_job(
        sweep, "9_corrupt", ["experiment=lebt_robustness", "experiment.seeds=[9]", "controller.es.k=5"], "{not json"
    )
    main([str(sweep), "--metric", "es.mean_reward", "--plot", "es.mean_reward"])
    out = capsys.readouterr().out
    assert "4 jobs with metrics, 3 failed" in out
    with (sweep / "aggregate.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [(r["controller.es.k"], r["metric"], r["n"]) for r in table] == [
        ("5", "es.mean_reward", "3"),
        ("15", "es.mean_reward", "1"),
    ]
    assert float(table[0]["ci95"]) == pytest.approx(T_975_2 / math.sqrt(3)) and table[1]["ci95"] == ""
    md = (sweep / "aggregate.md").read_text()
    assert "| 5 | es.mean_reward | 2.0 ± 2.5 | 3/3 |" in md
    assert "Failed jobs: 3" in md and "9_corrupt: metrics.json is not valid JSON" in md
    assert "4_x4: no metrics.json" in md and "(no folder) experiment=lebt_robustness experiment.seeds=[2]" in md
    assert (sweep / "aggregate_es.mean_reward.png").stat().st_size > 1000


def test_an_unknown_metric_to_plot_names_the_choices(tmp_path):
    with pytest.raises(ValueError, match=r"--plot='nope' is invalid; allowed: one of \['es.mean_reward'"):
        main([str(gain_sweep(tmp_path)), "--plot", "nope"])


def test_a_folder_without_jobs_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        main([str(tmp_path)])


def test_a_metric_glob_that_matches_nothing_is_refused_and_writes_nothing(tmp_path, capsys):
    sweep = gain_sweep(tmp_path)
    with pytest.raises(SystemExit) as err:
        main([str(sweep), "--metric", "es.nope*"])
    assert err.value.code == 2
    assert (
        "--metric=['es.nope*'] is invalid: no metric of the jobs matches; allowed: globs of ['es.mean_reward'"
        in capsys.readouterr().err
    )
    assert not (sweep / "aggregate.md").exists() and not (sweep / "aggregate.csv").exists()


def test_one_runs_folder_is_refused_as_a_sweep(tmp_path, capsys):
    run = write_job(tmp_path, "run", ["experiment=lebt_kv"], {"metrics": {"x": 1.0}})
    with pytest.raises(SystemExit):
        main([str(run)])
    assert "it is one run's folder" in capsys.readouterr().err and not (run / "aggregate.md").exists()

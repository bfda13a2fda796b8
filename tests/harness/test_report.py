"""The report's text, and the README's "What reproduces" table checked against the committed report it came from."""

import json
from pathlib import Path

from esdrl.harness.claims import judge_all
from esdrl.harness.report import README_BEGIN, README_END, claims_table, readme_block, render

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "docs" / "report"


def row(**fields):
    return {
        "id": "x",
        "study": "s",
        "section": "Sec",
        "claim": "a | b",
        "paper": "≈ 0.8",
        "value": "1 ± 2 (n=3)",
        "verdict": "holds",
        "why": "because",
        **fields,
    }


def test_the_claims_table_escapes_cells_and_bolds_the_verdict():
    table = claims_table([row(), row(verdict="does not hold", why="line\nbreak")])
    lines = table.splitlines()
    assert lines[0] == "| claim (paper section) | the paper | measured | verdict | why |"
    assert lines[2] == "| a \\| b (Sec) | ≈ 0.8 | 1 ± 2 (n=3) | **holds** | because |"
    assert lines[3].endswith("| **does not hold** | line break |")


def test_the_report_counts_the_verdicts_and_links_every_figure():
    text = render(
        [row(), row(verdict="not comparable")],
        {
            "lebt_kv": {
                "status": "OK",
                "x_peak_mm": 10.0,
                "y_peak_mm": 11.0,
                "x_mean_mm": 5.0,
                "y_mean_mm": 5.5,
                "r_max_mm": 25.4,
            }
        },
        {"lebt_kv": ["lebt_kv/figures/kv_solution.png"]},
        {"commit": "abc", "cpu": "cpu", "threads": 1},
    )
    assert "1 of 2 claims hold, 0 do not, 1 are not comparable." in text
    assert "![kv_solution](lebt_kv/figures/kv_solution.png)" in text
    assert "| OK | 10 | 11 | 5 | 5.5 | 25.4 |" in text


def test_the_readme_quotes_the_committed_report_and_the_report_follows_from_its_metrics():
    saved = json.loads((COMMITTED / "metrics.json").read_text())
    # every verdict and value in the committed report is what the claims give on its studies' own numbers
    assert judge_all(saved["studies"]) == saved["claims"]
    assert claims_table(saved["claims"]) in (COMMITTED / "report.md").read_text()
    readme = (ROOT / "README.md").read_text()
    start, end = readme.index(README_BEGIN), readme.index(README_END) + len(README_END)
    assert readme[start:end] == readme_block(saved["claims"]), (
        "README's claims table is stale: python scripts/update_readme_claims.py docs/report"
    )


def test_the_header_lists_the_overrides_and_says_a_run_with_them_is_not_the_published_one():
    published = render([row()], {}, {}, {"commit": "abc", "cpu": "cpu", "threads": 1, "overrides": []})
    assert "Commit `abc` on cpu, 1 thread(s). Overrides: none (the defaults)." in published
    assert "not the published settings" not in published
    tiny = render(
        [row()],
        {},
        {},
        {
            "commit": "abc",
            "dirty": True,
            "cpu": "cpu",
            "threads": 1,
            "overrides": ["experiment.overrides.scalar_tv=['experiment.seeds=[0]']"],
        },
    )
    assert "Commit `abc` with uncommitted changes" in tiny
    assert "Overrides: `experiment.overrides.scalar_tv=['experiment.seeds=[0]']`." in tiny
    assert "These are not the published settings" in tiny


def test_the_hyperparameter_table_sets_each_shipped_recipe_beside_the_papers_column():
    from esdrl.harness.report import hyperparameter_table

    recipe = {
        "agent": {
            "gamma": 0.98,
            "actor_lr": 0.001,
            "critic_lr": 0.001,
            "batch_size": 256,
            "tau": 0.05,
            "noise_sigma": 0.2,
            "network": {"width": 256, "depth": 3, "layer_norm": False},
        },
        "buffer": {"size": 1000000, "her_ratio": 0.8},
    }
    lines = hyperparameter_table({"fetch_moving_goal": recipe}).splitlines()
    assert lines[0] == "| hyperparameter | paper (robot) | fetch_moving_goal's shipped actor |"
    assert "| batch size | 256 | 256 |" in lines and "| target update τ | 0.005 | 0.05 |" in lines
    assert "| replay buffer | 1e+06 | 1e+06, HER 0.8 |" in lines


def test_the_training_curves_section_shows_the_figure_and_names_actors_shipped_without_one():
    header = {"commit": "abc", "cpu": "cpu", "threads": 1, "overrides": []}
    curves = {"figure": "figures/training_curves.png", "missing": ["lebt_robustness"]}
    text = render([row()], {}, {}, header, None, curves)
    section = text.split("## How the shipped actors were trained", 1)[1]
    assert "![training curves](figures/training_curves.png)" in section
    assert "No training curve was shipped with the actor of `lebt_robustness`" in section
    assert "How the shipped actors were trained" not in render([row()], {}, {}, header)
    assert "No training curve" not in render([row()], {}, {}, header, None, {"figure": "f.png", "missing": []})


def test_every_image_the_published_report_shows_is_published_beside_it():
    import re

    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", (COMMITTED / "report.md").read_text())
    assert "figures/training_curves.png" in links
    assert [link for link in links if not (COMMITTED / link).is_file()] == []

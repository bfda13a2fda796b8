"""Publish a main-job report: copy ``report.md``, ``metrics.json``, ``timings.json`` and the figures of a run folder of
``esdrl`` into ``docs/report/`` and rewrite the README's claims table from it (between the report markers).

    python scripts/update_readme_claims.py outputs/paper/<date>   # after `esdrl`
    python scripts/update_readme_claims.py docs/report            # the README from the committed report only

``tests/harness/test_report.py`` fails when the README and ``docs/report/metrics.json`` disagree.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from esdrl.harness.report import README_BEGIN, README_END, readme_block

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = ROOT / "docs" / "report"


def publish(run_dir: Path) -> None:
    """``run_dir``'s report, metrics, timings and figures into :data:`PUBLISHED` (replacing what was there)."""
    if run_dir.resolve() == PUBLISHED.resolve():
        return
    if PUBLISHED.exists():
        shutil.rmtree(PUBLISHED)
    PUBLISHED.mkdir(parents=True)
    for name in ("report.md", "metrics.json", "timings.json"):
        shutil.copy2(run_dir / name, PUBLISHED / name)
    for png in [*run_dir.glob("figures/*.png"), *run_dir.glob("*/figures/*.png")]:  # the job's, the studies'
        target = PUBLISHED / png.relative_to(run_dir)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(png, target)


def update_readme(readme: Path, claims: list[dict]) -> None:
    """Replace the README's generated block with the claims table of ``claims``."""
    text = readme.read_text()
    start, end = text.index(README_BEGIN), text.index(README_END) + len(README_END)
    readme.write_text(text[:start] + readme_block(claims) + text[end:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path, help="a run folder of `esdrl` (the main job), or docs/report")
    args = parser.parse_args()
    publish(args.run_dir)
    claims = json.loads((PUBLISHED / "metrics.json").read_text())["claims"]
    update_readme(ROOT / "README.md", claims)
    print(f"docs/report and README.md updated from {args.run_dir} ({len(claims)} claims)")


if __name__ == "__main__":
    main()

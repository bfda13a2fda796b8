"""Attach a training curve to an actor that was shipped before curves were kept, from a run that reproduced it.

Re-run the shipped actor's recipe (the command in its manifest, on the CPU model it names, with a fresh
``experiment.ship_to``); if the reproduced actor files are byte-identical to the shipped ones (SHA-256), the reproduced
run's curves *are* the shipped actor's, and this copies them beside it and records them in its manifest (``files``,
and ``curve`` saying how they were obtained). Anything else is refused: a curve of another actor is not this one's.

    python scripts/attach_training_curve.py --shipped checkpoints/fetch --reproduced /tmp/fetch_ship
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from esdrl.provenance import MANIFEST, file_sha256
from esdrl.training.checkpoint import write_text_atomic
from esdrl.training.curves import CURVE_PREFIX


def actor_hashes(folder: Path) -> dict[str, str]:
    return {p.name: file_sha256(p) for p in sorted(folder.glob("*.pt"))}


def attach(shipped: Path, reproduced: Path) -> list[str]:
    """Copy the reproduced run's curve files into ``shipped`` and record them in its manifest; returns their names.
    Raises ``ValueError`` unless every actor file of both folders is byte-identical and the reproduction has curves."""
    mine, theirs = actor_hashes(shipped), actor_hashes(reproduced)
    if not mine or mine != theirs:
        differ = sorted(n for n in set(mine) | set(theirs) if mine.get(n) != theirs.get(n)) or ["(no actor files)"]
        raise ValueError(f"the reproduced actors differ from the shipped ones: {', '.join(differ)}; nothing attached")
    curves = sorted(reproduced.glob(f"{CURVE_PREFIX}*.csv"))
    if not curves:
        raise ValueError(f"{reproduced} holds no {CURVE_PREFIX}*.csv: reproduce with a version that ships curves")
    manifest_path = shipped / MANIFEST
    manifest = json.loads(manifest_path.read_text())
    reproduced_by = json.loads((reproduced / MANIFEST).read_text())
    for curve in curves:
        shutil.copyfile(curve, shipped / curve.name)
        manifest["files"][curve.name] = file_sha256(shipped / curve.name)
    manifest["curve"] = {
        "how": "reproduced: the recipe re-run gave actor files byte-identical to these (SHA-256), so its curves are "
        "theirs",
        "command": reproduced_by["command"],
        "git_commit": reproduced_by["git_commit"],
        "cpu": reproduced_by["cpu"],
    }
    write_text_atomic(manifest_path, json.dumps(manifest, indent=2, allow_nan=False))
    return [c.name for c in curves]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shipped", type=Path, required=True, help="the shipped actor's folder (checkpoints/<plant>)")
    p.add_argument("--reproduced", type=Path, required=True, help="experiment.ship_to of the reproducing run")
    args = p.parse_args(argv)
    try:
        names = attach(args.shipped, args.reproduced)
    except ValueError as err:
        print(f"attach_training_curve: {err}", file=sys.stderr)
        return 1
    print(f"attached {', '.join(names)} to {args.shipped} (actor files byte-identical to the reproduction)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Fingerprints of the lockstep results, to show a change left behaviour alone.

Prints one sha256 line per file: ``runs.csv`` of ``tools/reproduce_paper.py --quick``, and the
``result.json``, ``ticks.jsonl`` and ``world.npz`` of ``sitl-mock sim`` on every shipped mission
(``mission_configs/*.toml``). None of them holds a wall-clock field (``timings.json``, which
does, is left out), so the same code gives the same lines; run it at two commits and diff:

    git worktree add /tmp/before REV && cp tools/lockstep_digest.py /tmp/before/tools/
    (cd /tmp/before && python tools/lockstep_digest.py) > a
    python tools/lockstep_digest.py > b && diff a b

Usage: ``python tools/lockstep_digest.py [--workers N]``
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The files of a lockstep run folder that hold results (timings.json holds wall times).
RESULT_FILES = ("result.json", "ticks.jsonl", "world.npz")


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def digest_lines(work: Path, workers: int) -> list[str]:
    """Run the quick sweep and every shipped mission under ``work``; their digest lines."""
    python = sys.executable
    # this checkout's code, whatever the interpreter has installed (an editable install of
    # another checkout, when run in a worktree of an older commit)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    quick = work / "quick"
    subprocess.run(
        [python, str(ROOT / "tools" / "reproduce_paper.py"), "--quick", "--quiet",
         "--workers", str(workers), "--out", str(quick)],
        check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    lines = [f"{sha256(quick / 'runs.csv')}  reproduce_paper --quick: runs.csv"]
    for mission in sorted((ROOT / "mission_configs").glob("*.toml")):
        out = work / "sim" / mission.stem
        subprocess.run(
            [python, "-m", "sitl_mock", "sim", str(mission), "--out", str(out), "--no-plot",
             "--quiet"],
            check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
        )  # fmt: skip
        lines += [f"{sha256(out / name)}  sim {mission.stem}: {name}" for name in RESULT_FILES]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2, help="the quick sweep's processes")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="lockstep-digest-") as work:
        for line in digest_lines(Path(work), args.workers):
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

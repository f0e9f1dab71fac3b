"""How fast a run folder replays: decision replay and playback, in log messages per second.

For each companion folder of RUN_DIR: the decision replay (``uavtrack replay``: the tlog through
the companion's session, the traffic log, every tick re-run) and a playback of its tlog as fast
as it goes, to a discarding sink (``uavtrack play --speed`` unbounded), then the fleet merged.

Usage: ``python tools/bench_replay.py RUN_DIR``  (e.g. a folder of ``sitl-mock run open_3uav``)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from replay.decisions import replay_companion
from replay.playback import play
from replay.run_folder import companion_folders


def _discard(_packet: bytes) -> None:
    """A sink that costs nothing: the figure is the reading and pacing, not the socket."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run_dir", type=Path)
    args = parser.parse_args()
    folders = companion_folders(args.run_dir)
    print(
        f"{'uav':>4} {'ticks':>6} {'verdict':>10} {'messages':>9} {'replay msg/s':>13} {'play msg/s':>11}"
    )
    for folder in folders:
        report = replay_companion(folder)
        started = time.perf_counter()
        stats = play([folder.tlog], _discard, speed=1e9)
        play_s = time.perf_counter() - started
        verdict = "identical" if report.identical else "DIVERGED"
        print(
            f"{folder.sysid:>4} {report.ticks:>6} {verdict:>10} {report.messages:>9} "
            f"{report.messages / report.seconds:>13.0f} {stats.packets / play_s:>11.0f}"
        )
    started = time.perf_counter()
    stats = play([f.tlog for f in folders], _discard, speed=1e9)
    play_s = time.perf_counter() - started
    print(
        f"fleet merged: {stats.packets} packets played in {play_s:.2f} s ({stats.packets / play_s:.0f} msg/s)"
    )


if __name__ == "__main__":
    main()

"""Capture step against link latency and loss: the fleet across hosts (``sitl-mock run --netns``).

    sudo python tools/netns_sweep.py [--mission three_areas_3uav] [--delays-ms 0,50,100,200]
        [--losses 0,0.01,0.05,0.1] [--jitter-share 0.3] [--speed 5] [--out runs/netns-sweep]

One live run per setting, one after another (each is a broker, the mock and a companion per
tracker, on their own network namespaces); every MQTT link and MAVLink radio gets the setting's
delay, a jitter of ``--jitter-share`` of it, and its loss. Prints a markdown table: outcome,
capture step and catcher from the mock's truth, and what the links did (the radio's measured
loss, the MQTT segments sent again). Needs root. docs/across-hosts.md holds a table it printed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
#: A live run's wall-time limit beyond the mission's own duration at the given speed.
SLACK_S = 120.0


@dataclass(frozen=True)
class Setting:
    """One point of the sweep: every link's delay, jitter and loss."""

    delay_ms: float
    jitter_ms: float
    loss: float

    @property
    def name(self) -> str:
        """A folder name: ``d100-j30-l0.05``."""
        return f"d{self.delay_ms:g}-j{self.jitter_ms:g}-l{self.loss:g}"


def settings(delays_ms: list[float], losses: list[float], jitter_share: float) -> list[Setting]:
    """Every delay with every loss; the jitter a share of the delay."""
    return [Setting(d, round(d * jitter_share, 1), p) for d in delays_ms for p in losses]


def link_totals(stats: dict[str, Any]) -> dict[str, float | int | None]:
    """The radios' measured loss (both directions) and the MQTT segments sent again."""
    packets = dropped = retransmitted = 0
    for name, link in stats.items():
        if name.startswith("radio-"):
            for direction in ("out", "back"):
                packets += link[direction]["packets"]
                dropped += link[direction]["dropped"]
        else:
            for conn in link["connections"]:
                retransmitted += conn["out"]["retransmitted"] + conn["back"]["retransmitted"]
    return {
        "radio_loss": round(dropped / packets, 3) if packets else None,
        "mqtt_retransmitted": retransmitted,
    }


def offboard_params(speed: float, offboard_loss_wall_s: float | None) -> list[str]:
    """PX4's offboard-loss timers scaled to wall time, as the live tests do
    (tests/companion/live.py): at ``--speed 5`` its 1 s is 200 ms of wall time, which a loaded
    machine misses on its own; these runs measure the links, not PX4's timer on a busy CPU."""
    if offboard_loss_wall_s is None:
        return []
    return [
        f"--param=COM_OF_LOSS_T={offboard_loss_wall_s * speed:g}",
        f"--param=COM_FAIL_ACT_T={5.0 * speed:g}",
    ]


def fly(
    mission: str,
    setting: Setting,
    speed: float,
    out: Path,
    timeout_s: float,
    extra: list[str],
) -> dict[str, Any]:
    """One live run of ``setting`` (``extra``: more ``sitl-mock run`` flags); its row."""
    folder = out / setting.name
    cmd = [
        sys.executable, "-m", "sitl_mock", "run", mission, "--speed", f"{speed:g}",
        "--out", str(folder), "--no-plot", "--netns",
        "--link-delay-ms", f"{setting.delay_ms:g}", "--link-jitter-ms", f"{setting.jitter_ms:g}",
        "--link-loss", f"{setting.loss:g}", *extra,
    ]  # fmt: skip
    start = time.perf_counter()
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
        code: int | str = done.returncode
    except subprocess.TimeoutExpired:
        code = "timeout"
    row: dict[str, Any] = {
        "setting": setting,
        "exit": code,
        "wall_s": round(time.perf_counter() - start, 1),
    }
    try:
        result = json.loads((folder / "result.json").read_text(encoding="utf-8"))
        row |= {
            "outcome": result["outcome"],
            "caught_step": result["caught_step"],
            "caught_by": result["caught_by"],
        }
        row |= link_totals(json.loads((folder / "links-stats.json").read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError):
        row["outcome"] = "no result"
    return row


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table."""
    lines = [
        "| delay ± jitter (ms) | loss | outcome | capture step | by | radio loss measured "
        "| MQTT segments sent again | wall s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s: Setting = r["setting"]
        lines.append(
            f"| {s.delay_ms:g} ± {s.jitter_ms:g} | {s.loss * 100:g} % | {r['outcome']} "
            f"| {r.get('caught_step') or '–'} | {r.get('caught_by') or '–'} "
            f"| {_percent(r.get('radio_loss'))} | {r.get('mqtt_retransmitted', '–')} "
            f"| {r['wall_s']:g} |"
        )
    return "\n".join(lines)


def _percent(value: float | None) -> str:
    return "–" if value is None else f"{value * 100:.1f} %"


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def main(argv: list[str] | None = None) -> int:
    """Fly every setting and print the table; 0 when every run caught the target."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--mission", default="three_areas_3uav")
    parser.add_argument("--delays-ms", type=_floats, default=[0.0, 50.0, 100.0, 200.0])
    parser.add_argument("--losses", type=_floats, default=[0.0, 0.01, 0.05, 0.10])
    parser.add_argument("--jitter-share", type=float, default=0.3)
    parser.add_argument("--speed", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "netns-sweep")
    parser.add_argument(
        "--timeout-s", type=float, help="per run (default: 400 steps at --speed, plus slack)"
    )
    parser.add_argument(
        "--offboard-loss-wall-s",
        type=float,
        default=1.0,
        help="PX4's offboard-loss timeout in wall seconds (scaled by --speed); 0: PX4's own",
    )
    parser.add_argument("--impair", choices=["all", "radio", "mqtt"], default="all")
    args = parser.parse_args(argv)
    timeout_s = args.timeout_s or 400 / args.speed + SLACK_S
    extra = ["--impair", args.impair]
    extra += offboard_params(args.speed, args.offboard_loss_wall_s or None)
    rows = []
    for setting in settings(args.delays_ms, args.losses, args.jitter_share):
        row = fly(args.mission, setting, args.speed, args.out, timeout_s, extra)
        print(
            f"{setting.name}: {row['outcome']} {row.get('caught_step') or ''} ({row['wall_s']} s)",
            file=sys.stderr,
        )
        rows.append(row)
    print(
        f"{args.mission} at --speed {args.speed:g}, {args.impair} links impaired, delays in"
        " flight time:\n"
    )
    print(markdown(rows))
    return 0 if all(r["outcome"] == "caught" for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())

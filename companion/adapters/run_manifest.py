"""What makes a companion's run folder self-describing: the mission flown, the decision log, the
software versions and the fingerprints of the keys (never the keys; docs/run-folders.md).

``mission.json`` is the mission exactly as the companion validated it (every default filled
in), so a replay needs nothing outside the folder. ``manifest.json`` (schema
``uavtrack.run-manifest/1``) names the versions of uavtrack, pymavlink and py_trees and the
SHA-256 fingerprints (first 16 hex digits) of the MAVLink signing key, this tracker's public
peer key and every roster key.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

from companion.adapters.fleet_keys import BusAuth
from companion.core.mission import Mission

MANIFEST_SCHEMA = "uavtrack.run-manifest/1"
#: The packages whose versions decide what a replay can reproduce.
VERSIONED = ("uavtrack", "pymavlink", "py_trees")
MISSION_FILE = "mission.json"
MANIFEST_FILE = "manifest.json"
#: The mission file the companion was started with, byte for byte (``--mission``).
MISSION_SOURCE_FILE = "mission.toml"
DECISIONS_FILE = "decisions.jsonl"
DECISION_TIMINGS_FILE = "decision-timings.jsonl"
DECISION_INPUTS_FILE = "decision-inputs.jsonl"


def fingerprint(material: bytes) -> str:
    """The first 16 hex digits of SHA-256: names a key without revealing it."""
    return hashlib.sha256(material).hexdigest()[:16]


def versions() -> dict[str, str | None]:
    """The installed versions of ``VERSIONED`` (None when one is not installed)."""
    found: dict[str, str | None] = {}
    for name in VERSIONED:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def key_fingerprints(signing_key: bytes | None, bus_auth: BusAuth) -> dict[str, Any]:
    """Fingerprints of every key the flight used."""
    raw = (Encoding.Raw, PublicFormat.Raw)
    private = bus_auth.get("private_key")
    roster = bus_auth.get("roster")
    return {
        "mavlink_signing": None if signing_key is None else fingerprint(signing_key),
        "peer_public": None
        if private is None
        else fingerprint(private.public_key().public_bytes(*raw)),
        "roster": {}
        if roster is None
        else {str(s): fingerprint(k.public_bytes(*raw)) for s, k in sorted(roster.items())},
        "insecure": bool(bus_auth.get("insecure", False)),
    }


def write_jsonl(path: Path, lines: Iterable[Mapping[str, Any]]) -> None:
    """One compact JSON object per line."""
    with path.open("w", encoding="utf-8") as f:
        for line in lines:
            f.write(json.dumps(line, separators=(",", ":"), allow_nan=False) + "\n")


def write_run_description(
    out_dir: Path,
    *,
    mission: Mission,
    sysid: int,
    signing_key: bytes | None,
    bus_auth: BusAuth,
    decisions_header: Mapping[str, Any],
    decisions: Iterable[Mapping[str, Any]],
    decision_times: Iterable[Mapping[str, Any]],
    decision_inputs: Iterable[Mapping[str, Any]] = (),
    mission_text: str | None = None,
) -> None:
    """Write ``mission.json`` (the mission as validated), the mission file as it was given
    (``mission.toml``, when known), ``manifest.json``, ``decisions.jsonl``, its timings and its
    input trail."""
    (out_dir / MISSION_FILE).write_text(
        json.dumps(mission.model_dump(mode="json"), indent=1) + "\n", encoding="utf-8"
    )
    if mission_text is not None:
        (out_dir / MISSION_SOURCE_FILE).write_text(mission_text, encoding="utf-8")
    write_jsonl(out_dir / DECISIONS_FILE, [decisions_header, *decisions])
    write_jsonl(out_dir / DECISION_TIMINGS_FILE, decision_times)
    write_jsonl(out_dir / DECISION_INPUTS_FILE, decision_inputs)
    manifest = {
        "schema": MANIFEST_SCHEMA,
        "sysid": sysid,
        "mission": MISSION_FILE,
        "mission_file": MISSION_SOURCE_FILE if mission_text is not None else None,
        "versions": versions(),
        "keys": key_fingerprints(signing_key, bus_auth),
        "files": {
            "tlog": f"uav{sysid}.tlog",
            "traffic": f"mqtt-uav{sysid}.jsonl",
            "decisions": DECISIONS_FILE,
            "decision_timings": DECISION_TIMINGS_FILE,
            "decision_inputs": DECISION_INPUTS_FILE,
        },
    }
    (out_dir / MANIFEST_FILE).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")

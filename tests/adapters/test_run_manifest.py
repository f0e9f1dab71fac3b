"""A companion's run folder describes itself without holding a key."""

from __future__ import annotations

import json
from pathlib import Path

from companion.adapters.fleet_keys import generate_fleet_keys, load_bus_auth
from companion.adapters.run_manifest import fingerprint, write_run_description
from companion.core.mission import parse_mission_dict
from companion.core.mission_loader import load_mission, shipped_missions_dir

SIGNING_KEY = bytes(range(32))


def test_the_folder_holds_the_mission_versions_and_fingerprints_never_keys(tmp_path: Path) -> None:
    mission = load_mission(shipped_missions_dir() / "open_3uav.toml")
    keys = generate_fleet_keys(tmp_path / "keys", [2, 3, 4])
    auth = load_bus_auth(2, keys.roster, keys.keys[2], insecure=False)
    out = tmp_path / "run"
    out.mkdir()
    write_run_description(
        out,
        mission=mission,
        sysid=2,
        signing_key=SIGNING_KEY,
        bus_auth=auth,
        decisions_header={"schema": "uavtrack.decisions/1"},
        decisions=[{"tick": 0}],
        decision_times=[{"tick": 0, "clock_s": 1.5}],
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["versions"]) == {"uavtrack", "pymavlink", "py_trees"}
    assert manifest["keys"]["mavlink_signing"] == fingerprint(SIGNING_KEY)
    assert sorted(manifest["keys"]["roster"]) == ["2", "3", "4"]
    assert manifest["keys"]["peer_public"] == manifest["keys"]["roster"]["2"]
    assert parse_mission_dict(json.loads((out / "mission.json").read_text())) == mission
    everything = b"".join(p.read_bytes() for p in out.iterdir())
    assert SIGNING_KEY.hex().encode() not in everything
    private = keys.keys[2].read_bytes()
    assert all(line not in everything for line in private.splitlines() if len(line) > 20)
    assert (out / "decisions.jsonl").read_text().splitlines() == [
        '{"schema":"uavtrack.decisions/1"}',
        '{"tick":0}',
    ]


def test_the_mission_file_as_given_is_copied_byte_for_byte(tmp_path: Path) -> None:
    path = shipped_missions_dir() / "open_field.toml"
    text = path.read_text(encoding="utf-8") + "# a comment the validated mission.json drops\n"
    out = tmp_path / "run"
    out.mkdir()
    write_run_description(
        out,
        mission=load_mission(path),
        sysid=2,
        signing_key=None,
        bus_auth={"insecure": True},
        decisions_header={},
        decisions=[],
        decision_times=[],
        mission_text=text,
    )
    assert (out / "mission.toml").read_text(encoding="utf-8") == text
    assert json.loads((out / "manifest.json").read_text())["mission_file"] == "mission.toml"


def test_without_the_file_the_manifest_says_so(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    write_run_description(
        out,
        mission=load_mission(shipped_missions_dir() / "open_field.toml"),
        sysid=2,
        signing_key=None,
        bus_auth={"insecure": True},
        decisions_header={},
        decisions=[],
        decision_times=[],
    )
    assert not (out / "mission.toml").exists()
    assert json.loads((out / "manifest.json").read_text())["mission_file"] is None

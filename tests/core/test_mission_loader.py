"""Every bad mission file fails as one ConfigError naming the file, the dotted key, the bad value
and what is allowed; validation imports nothing heavy and fails fast."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from companion.core.mission import ConfigError
from companion.core.mission_checks import MAX_MAP_CELLS
from companion.core.mission_loader import (
    MAX_FILE_BYTES,
    load_mission,
    parse_mission,
    validate_mission_file,
)

ROOT = Path(__file__).resolve().parents[2]
BASE = (ROOT / "mission_configs" / "three_areas_3uav.toml").read_text(encoding="utf-8")
KNOWN_AREA = 'kind = "known"\nx = [40, 80]'
HEAVY = ("numpy", "scipy", "py_trees", "pymavlink", "aiomqtt", "amqtt", "matplotlib")


@dataclass(frozen=True)
class Bad:
    """A bad file: ``BASE`` with each ``old`` replaced by its ``new``, written in ``encoding``,
    and what the error says."""

    edits: tuple[tuple[str, str], ...]
    key: str
    says: tuple[str, ...]
    encoding: str = "utf-8"

    def text(self) -> str:
        text = BASE
        for old, new in self.edits:
            assert old in text
            text = text.replace(old, new, 1)
        return text

    def write(self, path: Path) -> Path:
        path.write_bytes(self.text().encode(self.encoding))
        return path


def bad(old: str, new: str, key: str, *says: str) -> Bad:
    return Bad(((old, new),), key, says)


CASES = {
    "negative-seed": bad(
        "seed = 7", "seed = -1", "mission.seed", "got -1", "greater than or equal to 0"
    ),
    "seed-over-2^32-1": bad(
        "seed = 7",
        "seed = 4294967296",
        "mission.seed",
        "4294967296",
        "less than or equal to 4294967295",
    ),
    "toml-nesting-5000": bad(
        "seed = 7", "seed = " + "[" * 5000 + "]" * 5000, "mission.seed", "nest deeper than 8"
    ),
    "toml-inline-table-nesting": bad(
        "seed = 7", "seed = " + "{a = " * 50 + "1" + "}" * 50, "mission.seed", "nest deeper than 8"
    ),
    "toml-dotted-key-5000": bad(
        "seed = 7",
        "seed" + ".a" * 5000 + " = 1",
        "mission.seed.a.a.a.a.a.a.a...",
        "more than 8 parts",
    ),
    "toml-header-depth": bad(
        "[target]", "[target" + ".a" * 20 + "]", "target.a.a.a.a.a.a.a...", "more than 8 parts"
    ),
    "non-utf8-byte": Bad(
        (('name = "three_areas_3uav"', 'name = "caf\xe9"'),),
        "mission.name",
        ("not UTF-8: byte 0xe9 at line 4, column 12",),
        encoding="latin-1",
    ),
    "toml-syntax": bad("seed = 7", "seed = = 7", "mission.seed", "not valid TOML", "line 5"),
    "map-4096x4096": bad(
        "width = 120\nheight = 60",
        "width = 4096\nheight = 4096",
        "map",
        "4096 x 4096 = 16777216 cells",
        f"at most {MAX_MAP_CELLS}",
        "256 MiB",
    ),
    "map-width-over-4096": bad("width = 120", "width = 5000", "map.width", "5000", "4096"),
    "sysid-of-the-target": bad(
        "[target]\nstart = [30, 30]",
        "[target]\nsysid = 3\nstart = [30, 30]",
        "pursuers.sysids[1]",
        "sysid 3 is the target's",
        "target.sysid",
    ),
    "sysid-over-255": bad(
        "sysids = [2, 3, 4]", "sysids = [2, 3, 256]", "pursuers.sysids[2]", "256", "255"
    ),
    "sysid-0": bad("sysids = [2, 3, 4]", "sysids = [0, 3, 4]", "pursuers.sysids[0]", "got 0", "1"),
    "duplicate-sysids": bad(
        "sysids = [2, 3, 4]",
        "sysids = [2, 3, 3]",
        "pursuers.sysids[2]",
        "sysid 3 is also pursuers.sysids[1]",
        "unique",
    ),
    "altitude-1e9": bad(
        "altitude_m = 20.0",
        "altitude_m = 1e9",
        "map.altitude_m",
        "1000000000.0",
        "less than or equal to 500",
    ),
    "altitude-below-1": bad(
        "altitude_m = 20.0",
        "altitude_m = 0.5",
        "map.altitude_m",
        "0.5",
        "greater than or equal to 1",
    ),
    "altitude-string": bad(
        "altitude_m = 20.0",
        'altitude_m = "12"',
        "map.altitude_m",
        "'12' (a string)",
        "valid number",
    ),
    "cell-1e7": bad(
        "cell_m = 5.0", "cell_m = 1e7", "map.cell_m", "10000000.0", "less than or equal to 100"
    ),
    "tick-1e12": bad(
        "tick_s = 1.0",
        "tick_s = 1e12",
        "mission.tick_s",
        "1000000000000.0",
        "less than or equal to 60",
    ),
    "tick-zero": bad("tick_s = 1.0", "tick_s = 0.0", "mission.tick_s", "0.0", "0.01"),
    "max-steps-float": bad(
        "max_steps = 400", "max_steps = 400.0", "mission.max_steps", "400.0 (a float)", "integer"
    ),
    "max-steps-over-100000": bad(
        "max_steps = 400", "max_steps = 100001", "mission.max_steps", "100001", "100000"
    ),
    "target-speed-over-10": bad(
        "speed_cells_per_step = 1.0",
        "speed_cells_per_step = 11.0",
        "target.speed_cells_per_step",
        "11.0",
        "10",
    ),
    "speed-ratio-zero": bad(
        "speed_ratio = 1.25", "speed_ratio = 0", "pursuers.speed_ratio", "got 0", "greater than 0"
    ),
    "capture-radius-over-32": bad(
        "capture_radius_cells = 1.0",
        "capture_radius_cells = 33.0",
        "mission.capture_radius_cells",
        "33.0",
        "32",
    ),
    "sensor-range-over-64": bad(
        "sensor_range_cells = 6.0",
        "sensor_range_cells = 65.0",
        "pursuers.sensor_range_cells",
        "65.0",
        "64",
    ),
    "boolean-string": bad(
        "vtbt = true", 'vtbt = "yes"', "pursuers.vtbt", "'yes' (a string)", "valid boolean"
    ),
    "overlapping-tracker-starts": bad(
        "starts = [[2, 20], [2, 30], [2, 40]]",
        "starts = [[2, 20], [2, 30], [2, 20]]",
        "pursuers.starts[2]",
        "cell [2, 20] is also pursuers.starts[0]",
    ),
    "tracker-start-off-map": bad(
        "starts = [[2, 20], [2, 30], [2, 40]]",
        "starts = [[2, 20], [2, 30], [2, 60]]",
        "pursuers.starts[2]",
        "[2, 60]",
        "outside the 120x60 map",
    ),
    "tracker-start-on-obstacle": Bad(
        (
            (KNOWN_AREA, f"{KNOWN_AREA}\ncells = [[41, 5]]"),
            ("[2, 40]]", "[41, 5]]"),
        ),
        "pursuers.starts[2]",
        ("cell [41, 5] is an obstacle",),
    ),
    "generator-too-many-rectangles": Bad(
        (
            ("width = 120\nheight = 60", "width = 1000\nheight = 600"),
            (
                'x = [80, 120]\ngenerator = { kind = "rectangles", density = 0.22, min_size = 2,',
                'x = [80, 1000]\ngenerator = { kind = "rectangles", density = 0.6, min_size = 1,',
            ),
            ("max_size = 6 }\n\n[target]", "max_size = 1 }\n\n[target]"),
        ),
        "map.areas[2].generator",
        ("552000 cells in sides 1..1 is about 331200 rectangles", "at most 50000 in all"),
    ),
    "generators-too-many-rectangles-together": Bad(
        (
            ("width = 120\nheight = 60", "width = 120\nheight = 1500"),
            ("density = 0.22, min_size = 2,", "density = 0.6, min_size = 1,"),
            ("max_size = 6 }", "max_size = 1 }"),
            ("density = 0.22, min_size = 2,", "density = 0.6, min_size = 1,"),
            ("max_size = 6 }", "max_size = 1 }"),
        ),
        "map.areas[2].generator",
        ("about 36000 rectangles, 72000 with the areas before",),
    ),
    "generator-min-over-max": bad(
        "min_size = 2, max_size = 6",
        "min_size = 7, max_size = 6",
        "map.areas[1].generator.min_size",
        "7 must be <= max_size 6",
    ),
    "target-start-off-map": bad(
        "start = [30, 30]", "start = [140, 30]", "target.start", "[140, 30]", "outside the 120x60"
    ),
    "target-start-on-obstacle": Bad(
        (
            (KNOWN_AREA, f'{KNOWN_AREA}\nrows = ["#"]\nrows_origin = [45, 30]'),
            ("start = [30, 30]", "start = [45, 30]"),
        ),
        "target.start",
        ("cell [45, 30] is an obstacle",),
    ),
    "starts-closer-than-the-separation": bad(
        "[pursuers]",
        "[pursuers]\nseparation_m = 60.0",
        "pursuers.starts[1]",
        "cell [2, 30] is 50 m from pursuers.starts[0]",
        "at least pursuers.separation_m = 60 m apart",
    ),
    "start-outside-the-fence": bad(
        "altitude_m = 20.0",
        "altitude_m = 20.0\nfence_margin_m = 15.0",
        "pursuers.starts[0]",
        "cell [2, 20] is 12.5 m from the map's edge, outside the fence",
    ),
    "fence-leaves-no-room": bad(
        "altitude_m = 20.0",
        "altitude_m = 20.0\nfence_margin_m = 160.0",
        "map.fence_margin_m",
        "no room is left inside the fence",
    ),
    "icao-address-over-24-bits": bad(
        "icao_address = 0xA1B2C3",
        "icao_address = 0x1000000",
        "target.icao_address",
        "got 16777216",
        "less than or equal to 16777215",
    ),
    "icao-address-as-a-string": bad(
        "icao_address = 0xA1B2C3",
        'icao_address = "A1B2C3"',
        "target.icao_address",
        "(a string)",
    ),
    "callsign-not-upper-case": bad(
        "icao_address = 0xA1B2C3",
        'icao_address = 0xA1B2C3\ncallsign = "tgt 1"',
        "target.callsign",
        "should match pattern",
    ),
    "too-many-decoys": bad(
        "icao_address = 0xA1B2C3",
        "icao_address = 0xA1B2C3\ndecoys = 17",
        "target.decoys",
        "less than or equal to 16",
    ),
    "unknown-key": bad(
        "[pursuers]", "[pursuers]\ncolour = 'red'", "pursuers.colour", "unknown key"
    ),
    "key-with-a-newline-stays-one-line": bad(
        "[pursuers]", '[pursuers]\n"a\\nb" = 1', "pursuers.a\\nb", "unknown key"
    ),
    "long-key-is-cut": bad(
        "[pursuers]",
        "[pursuers]\n" + "k" * 500 + " = 1",
        "pursuers." + "k" * 88 + "...",
        "unknown key",
    ),
}


@pytest.mark.parametrize("case", list(CASES.values()), ids=list(CASES))
def test_a_bad_file_names_file_key_value_and_bound(case: Bad, tmp_path: Path) -> None:
    path = case.write(tmp_path / "bad.toml")
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    error = info.value
    assert (error.source, error.key) == (str(path), case.key)
    assert str(error).startswith(f"{path}: {case.key}: ")
    for fragment in case.says:
        assert fragment in error.reason
    assert "\n" not in str(error)


def test_a_file_over_the_size_limit_is_not_read_through(tmp_path: Path) -> None:
    path = tmp_path / "huge.toml"
    path.write_text(BASE + "#" * MAX_FILE_BYTES, encoding="utf-8")
    with pytest.raises(ConfigError, match=f"larger than {MAX_FILE_BYTES} bytes") as info:
        load_mission(path)
    assert info.value.source == str(path)
    with pytest.raises(ConfigError, match=f"at most {MAX_FILE_BYTES}"):
        parse_mission(BASE + "#" * MAX_FILE_BYTES, source="text")


@pytest.mark.parametrize(
    "path", sorted((ROOT / "mission_configs").glob("*.toml")), ids=lambda p: p.stem
)
def test_shipped_missions_validate(path: Path) -> None:
    first = validate_mission_file(path).pursuers.sysid_list()[0]
    assert validate_mission_file(path, sysid=first).pursuers.sysid_list()[0] == first


def test_validate_rejects_a_sysid_that_is_not_a_tracker() -> None:
    with pytest.raises(ConfigError) as info:
        validate_mission_file("three_areas_3uav", sysid=5)
    assert info.value.key == "pursuers.sysids"
    assert info.value.reason == "--sysid 5 is not a tracker of this mission [2, 3, 4]"
    assert info.value.source.endswith("three_areas_3uav.toml")


def test_flying_needs_the_targets_icao_address(tmp_path: Path) -> None:
    path = tmp_path / "anonymous.toml"
    path.write_text(BASE.replace("icao_address = 0xA1B2C3\n", ""), encoding="utf-8")
    assert validate_mission_file(path).target.icao_address is None  # the lockstep needs none
    with pytest.raises(ConfigError) as info:
        validate_mission_file(path, sysid=2)
    assert (info.value.source, info.value.key) == (str(path), "target.icao_address")
    assert "every ADS-B aircraft in range would be taken for the target" in info.value.reason


PROBE = """
import json, sys, time
start = time.perf_counter()
from companion.core.mission import ConfigError
from companion.core.mission_loader import validate_mission_file
try:
    validate_mission_file(sys.argv[1])
    error = None
except ConfigError as exc:
    error = str(exc)
wall_s = time.perf_counter() - start
heavy = sorted(m for m in json.loads(sys.argv[2]) if m in sys.modules)
print(json.dumps({"error": error, "heavy": heavy, "wall_s": wall_s}))
"""


@pytest.mark.parametrize(
    "case", ["toml-nesting-5000", "non-utf8-byte", "map-4096x4096", "altitude-string"]
)
def test_validation_imports_nothing_heavy_and_fails_fast(case: str, tmp_path: Path) -> None:
    path = CASES[case].write(tmp_path / "bad.toml")
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, str(path), json.dumps(HEAVY)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
        cwd=tmp_path,
    )
    probe = json.loads(proc.stdout)
    assert probe["error"].startswith(f"{path}: {CASES[case].key}: ")
    assert probe["heavy"] == []
    # Imports and validation together; about 0.4 s on an idle machine. The bound is generous so
    # that a loaded machine does not fail it; the lightness is what the line above asserts.
    assert probe["wall_s"] < 3.0


def test_sysid_1_flies_a_single_vehicle_as_in_px4_sitl(tmp_path: Path) -> None:
    text = (ROOT / "mission_configs" / "open_field.toml").read_text(encoding="utf-8")
    path = tmp_path / "single.toml"
    path.write_text(text.replace("sysids = [2]", "sysids = [1]"), encoding="utf-8")
    assert "sysids = [1]" in path.read_text(encoding="utf-8")
    assert validate_mission_file(path, sysid=1).pursuers.sysid_list() == (1,)

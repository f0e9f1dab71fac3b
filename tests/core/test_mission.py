"""The mission schema: every shipped mission loads; bad input names the file and the dotted key."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.core.mission import ConfigError, Mission
from companion.core.mission_loader import (
    load_mission,
    parse_mission,
    resolve_mission_path,
    shipped_mission_names,
    shipped_missions_dir,
)
from tests.core.mission_texts import MINIMAL

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = sorted((ROOT / "mission_configs").glob("*.toml"))


def test_at_least_the_documented_missions_ship() -> None:
    names = {p.stem for p in MISSIONS}
    assert {"three_areas", "three_areas_3uav", "open_3uav", "open_field"} <= names


def test_readme_documents_every_key() -> None:
    readme = (ROOT / "mission_configs" / "README.md").read_text(encoding="utf-8")

    def keys(model: type, prefix: str) -> list[str]:
        out = []
        for name, _field in model.model_fields.items():  # type: ignore[attr-defined]
            out.append(f"{prefix}{name}")
        return out

    from companion.core import mission_sections as m

    expected = (
        keys(m.MissionSection, "mission.")
        + keys(m.MapSection, "map.")
        + keys(m.Origin, "map.origin.")
        + keys(m.MapChanges, "map.changes.")
        + keys(m.AreaSpec, "map.areas[].")
        + keys(m.RectangleGenerator, "map.areas[].generator.")
        + keys(m.TargetSection, "target.")
        + keys(m.RouteSpec, "target.route.")
        + keys(m.PursuersSection, "pursuers.")
        + keys(m.PlannersSection, "planners.")
    )
    missing = [k for k in expected if f"`{k}`" not in readme]
    assert missing == []


@pytest.mark.parametrize(
    ("old", "new", "key", "reason"),
    [
        pytest.param(
            "x = [14, 20]",
            "x = [14, 30]",
            "map.areas[2].x",
            "end 30 > map.width 20",
            id="area-past-edge",
        ),
        pytest.param("x = [8, 14]", "x = [9, 14]", "map.areas[1].x", "gap", id="area-gap"),
        pytest.param(
            'kind = "known"', 'kind = "forest"', "map.areas[1].kind", "open", id="bad-kind"
        ),
        pytest.param("width = 20", "width = -3", "map.width", "greater", id="negative-width"),
        pytest.param(
            "start = [3, 5]", "start = [3, 50]", "target.start", "outside", id="target-off-map"
        ),
        pytest.param(
            "starts = [[0, 5]]",
            "starts = [[0, 5], [1, 5]]",
            "pursuers.starts",
            "2 starts",
            id="start-count",
        ),
        pytest.param(
            "starts = [[0, 5]]",
            "starts = [[9, 2]]",
            "pursuers.starts[0]",
            "obstacle",
            id="start-on-obstacle",
        ),
        pytest.param(
            "cells = [[9, 2], [10, 2]]",
            "cells = [[2, 2]]",
            "map.areas[1].cells[0]",
            "outside",
            id="cell-outside-area",
        ),
        pytest.param(
            'rows = ["..#...", "......"]',
            'rows = ["..x..."]',
            "map.areas[1].rows[0]",
            "'#'",
            id="bad-row-char",
        ),
        pytest.param(
            "[pursuers]",
            "[pursuers]\nspeed_ratio = nan",
            "pursuers.speed_ratio",
            "finite",
            id="nan-speed",
        ),
        pytest.param(
            "[pursuers]",
            "[pursuers]\ncolour = 'red'",
            "pursuers.colour",
            "unknown key",
            id="unknown-key",
        ),
        pytest.param('name = "t"', 'name = "has space"', "mission.name", "pattern", id="bad-name"),
        pytest.param(
            "[pursuers]",
            '[planners]\npath_following = "smooth"\n[pursuers]',
            "planners.path_following",
            "'any_angle' or 'cell_centres'",
            id="bad-path-following",
        ),
        pytest.param(
            "[pursuers]",
            "[planners]\nshortcut_paths = true\n[pursuers]",
            "planners.shortcut_paths",
            "unknown key",
            id="retired-shortcut-paths",
        ),
    ],
)
def test_errors_name_file_and_dotted_key(old: str, new: str, key: str, reason: str) -> None:
    assert old in MINIMAL
    with pytest.raises(ConfigError) as info:
        parse_mission(MINIMAL.replace(old, new, 1), source="bad.toml")
    assert info.value.source == "bad.toml"
    assert info.value.key == key
    assert reason in info.value.reason
    assert str(info.value).startswith(f"bad.toml: {key}: ")


def test_missing_file_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_mission(tmp_path / "nope.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[mission\nname=")
    with pytest.raises(ConfigError, match="not valid TOML") as info:
        load_mission(broken)
    assert info.value.source == str(broken)


@pytest.mark.parametrize("name", ["three_areas", "three_areas.toml"], ids=["bare", "with-suffix"])
def test_a_bundled_mission_loads_by_name_from_anywhere(
    name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert resolve_mission_path(name) == shipped_missions_dir() / "three_areas.toml"
    assert (
        load_mission(name).mission.name
        == load_mission(ROOT / "mission_configs" / "three_areas.toml").mission.name
    )


def test_a_local_file_wins_over_a_bundled_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "open_field.toml").write_text(MINIMAL)
    assert resolve_mission_path("open_field.toml") == Path("open_field.toml")
    assert load_mission("open_field.toml").mission.name == "t"
    # a path with a folder is never redirected, even when it does not exist
    assert resolve_mission_path("sub/open_field.toml") == Path("sub/open_field.toml")


def test_an_unknown_name_lists_the_bundled_missions(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert shipped_mission_names() == sorted(p.stem for p in MISSIONS)
    with pytest.raises(
        ConfigError, match="bundled missions: " + ", ".join(shipped_mission_names())
    ):
        load_mission("nope")


def test_models_are_frozen_and_overrides_revalidate() -> None:
    mission = parse_mission(MINIMAL)
    with pytest.raises(Exception, match="frozen"):
        mission.pursuers.speed_ratio = 3.0  # type: ignore[misc]
    faster = mission.with_overrides(pursuers={"speed_ratio": 1.5})
    assert isinstance(faster, Mission)
    assert faster.pursuers.speed_ratio == 1.5
    with pytest.raises(ConfigError, match=r"pursuers\.speed_ratio"):
        mission.with_overrides(pursuers={"speed_ratio": -1.0})


def test_default_sysids_start_at_two() -> None:
    mission = parse_mission(
        MINIMAL.replace("count = 1\nstarts = [[0, 5]]", "count = 2\nstarts = [[0, 5], [0, 6]]")
    )
    assert mission.pursuers.sysid_list() == (2, 3)

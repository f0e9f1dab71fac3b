"""The TOML guards: nesting and dotted-key depth bounded, strings and comments not mistaken for
structure, and the key named at a position."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from companion.core.mission_toml import MAX_KEY_PARTS, MAX_NESTING, key_at, structure_problem

ROOT = Path(__file__).resolve().parents[2]


def nested(levels: int) -> str:
    return "[" * levels + "]" * levels


@pytest.mark.parametrize(
    "text",
    [
        pytest.param(f"a = {nested(MAX_NESTING)}", id="arrays-at-the-limit"),
        pytest.param(
            "a = " + "{b = " * (MAX_NESTING - 1) + "{}" + "}" * (MAX_NESTING - 1),
            id="tables-at-the-limit",
        ),
        pytest.param(".".join(["k"] * MAX_KEY_PARTS) + " = 1", id="dotted-key-at-the-limit"),
        pytest.param(f"a = '{nested(40)}'", id="brackets-in-a-literal-string"),
        pytest.param(f'a = "x\\"{nested(40)}"', id="brackets-after-an-escaped-quote"),
        pytest.param(f'a = """\n{nested(40)}\n"""', id="brackets-in-a-multiline-string"),
        pytest.param(f"a = '''{nested(40)}''''", id="multiline-literal-ending-in-a-quote"),
        pytest.param(f"a = 1 # {nested(40)}", id="brackets-in-a-comment"),
        pytest.param("a = [\n  [1, 2],  # [[[[[[[[[[\n  [3, 4],\n]", id="multiline-array"),
        pytest.param("a = [1.5, 2.5e3, 1979-05-27T07:32:00.999]", id="floats-and-dates"),
        pytest.param("a = [1, 2, 3.5, 4, 5.5, 6, 7.5, 8, 9.5, 10, 11.5]", id="integers-and-floats"),
        pytest.param(f'"{".".join(["k"] * 40)}" = 1', id="dots-in-a-quoted-key"),
    ],
)
def test_valid_toml_within_the_limits_passes(text: str) -> None:
    tomllib.loads(text)  # the case itself is valid TOML
    assert structure_problem(text) is None


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        pytest.param(f"a = {nested(MAX_NESTING + 1)}", "a", "nest deeper", id="arrays"),
        pytest.param("[t]\na = " + "{b = " * 9 + "1" + "}" * 9, "t.a", "nest deeper", id="tables"),
        pytest.param("[t]\na = [{b = " + nested(8) + "}]", "t.a", "nest deeper", id="mixed"),
        pytest.param(
            ".".join(["k"] * (MAX_KEY_PARTS + 1)) + " = 1",
            "k.k.k.k.k.k.k.k...",
            "more than 8 parts",
            id="dotted-key",
        ),
        pytest.param(
            "[" + ".".join(["k"] * 20) + "]", "k.k.k.k.k.k.k.k...", "more than 8 parts", id="header"
        ),
        pytest.param(
            "a = {" + ".".join(["k"] * 20) + " = 1}", "a", "more than 8 parts", id="inline-key"
        ),
        pytest.param(
            ".".join(["k"] * MAX_KEY_PARTS) + ".1,2 = 1",
            "k.k.k.k.k.k.k.k...",
            "more than 8 parts",
            id="dotted-key-running-into-integers",
        ),
    ],
)
def test_too_deep_is_reported_with_its_key(text: str, key: str, reason: str) -> None:
    problem = structure_problem(text)
    assert problem is not None
    assert problem[0] == key
    assert reason in problem[1]


@pytest.mark.parametrize(
    ("prefix", "key"),
    [
        pytest.param("[mission]\nname = 'x", "mission.name", id="in-a-value"),
        pytest.param("[mission]\nname = 'x'\n# a comm", "mission", id="between-keys"),
        pytest.param(
            "[[map.areas]]\n[[map.areas]]\ncells = [[1, ", "map.areas[1].cells", id="array-table"
        ),
        pytest.param(
            "[[map.areas]]\nkind = 'open'\n[map.areas.generator]\nseed = ",
            "map.areas[0].generator.seed",
            id="sub-table-of-an-array-table",
        ),
        pytest.param("top = ", "top", id="root-table"),
        pytest.param("", "", id="empty"),
    ],
)
def test_key_at_names_the_key_being_written(prefix: str, key: str) -> None:
    assert key_at(prefix) == key


@pytest.mark.parametrize(
    "text", ['a = "unterminated', "a = '''open", "[unclosed", "= 1", "]]]", "a.= 1"], ids=repr
)
def test_text_that_is_not_toml_is_left_to_tomllib(text: str) -> None:
    assert structure_problem(text) is None
    with pytest.raises(tomllib.TOMLDecodeError):
        tomllib.loads(text)


@pytest.mark.parametrize(
    "path", sorted((ROOT / "mission_configs").glob("*.toml")), ids=lambda p: p.stem
)
def test_shipped_missions_pass(path: Path) -> None:
    assert structure_problem(path.read_text(encoding="utf-8")) is None

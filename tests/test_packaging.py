"""The distribution: every package is listed, a plain (non-editable) wheel install carries the
bundled missions, so ``companion --mock`` and ``sitl-mock sim <name>`` work outside the checkout,
and the companion runs on the lean dependency set (without the ``sim`` extra)."""

from __future__ import annotations

import json
import os
import re
import shutil
import site
import subprocess
import sys
import sysconfig
import tomllib
import venv
import zipfile
from importlib.metadata import PackageNotFoundError, packages_distributions, requires
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _pyproject() -> dict[str, Any]:
    with (ROOT / "pyproject.toml").open("rb") as f:
        return tomllib.load(f)


def _setuptools() -> dict[str, object]:
    tool: dict[str, object] = _pyproject()["tool"]["setuptools"]
    return tool


def _name(requirement: str) -> str:
    """The normalised distribution name of a requirement string (``py-trees>=2`` → ``py_trees``)."""
    match = re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", requirement)
    assert match is not None, requirement
    return re.sub(r"[-_.]+", "_", match.group(0)).lower()


def test_every_package_of_the_tree_is_listed() -> None:
    listed = set(_setuptools()["packages"])  # type: ignore[call-overload]
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for top in ("companion", "replay", "sitl_mock")
        for init in (ROOT / top).rglob("__init__.py")
    }
    assert listed == found | {"companion.missions"}
    assert _setuptools()["package-dir"] == {"companion.missions": "mission_configs"}


# -- the wheel ------------------------------------------------------------------------------------


def _site_dirs() -> list[str]:
    """Where the running interpreter's installed distributions live (venv or system)."""
    dirs = [*site.getsitepackages(), sysconfig.get_paths()["purelib"]]
    dirs.append(sysconfig.get_paths()["platlib"])
    if site.ENABLE_USER_SITE:
        dirs.append(site.getusersitepackages())
    return [d for d in dict.fromkeys(dirs) if Path(d).is_dir()]


def _venv_seeing_our_dependencies(env_dir: Path) -> Path:
    """A fresh venv whose site-packages points at ours by a ``.pth``; returns its bin folder.

    It works the same from a user's venv and from a system install: the dependencies come from
    whatever environment runs the tests, while uavtrack itself is installed into the new venv.
    A ``.pth`` line only appends a folder to ``sys.path`` (the ``.pth`` files inside it are not
    run), so an editable install of uavtrack in our environment stays invisible there.
    """
    venv.create(env_dir, with_pip=False, symlinks=os.name != "nt")
    bin_dir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    target_site = subprocess.run(
        [
            str(bin_dir / "python"),
            "-c",
            "import sysconfig; print(sysconfig.get_paths()['purelib'])",
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout.strip()
    Path(target_site, "uavtrack_test_dependencies.pth").write_text(
        "".join(f"{d}\n" for d in _site_dirs()), encoding="utf-8"
    )
    return bin_dir


#: What a clone does not have (.gitignore), and what must not reach a build.
NOT_IN_A_CLONE = (
    ".git",
    "build",
    "dist",
    "runs",
    "*.egg-info",
    "__pycache__",
    ".*_cache",
    ".hypothesis",
)


def _clean_copy(tmp_path: Path) -> str:
    """The tree as a clone has it: setuptools builds in ``build/`` inside the source folder, and
    a stale copy there of a since-deleted module would end up in the wheel."""
    ignore = shutil.ignore_patterns(*NOT_IN_A_CLONE)

    def skip(folder: str, names: list[str]) -> set[str]:
        venvs = {n for n in names if (Path(folder) / n / "pyvenv.cfg").is_file()}
        return set(ignore(folder, names)) | venvs

    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=skip)
    return str(source)


@pytest.mark.integration
def test_a_wheel_install_flies_the_bundled_missions(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "-q",
            "--no-deps",
            "-w",
            str(dist),
            _clean_copy(tmp_path),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = dist.glob("uavtrack-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {p.name for p in (ROOT / "mission_configs").iterdir() if p.suffix in (".toml", ".md")}
    assert {f"companion/missions/{n}" for n in shipped} <= names
    page = {p.name for p in (ROOT / "companion" / "view" / "static").iterdir()}
    assert {f"companion/view/static/{n}" for n in page} <= names  # the live map, no build step

    env_dir = tmp_path / "venv"
    bin_dir = _venv_seeing_our_dependencies(env_dir)
    python = bin_dir / "python"
    # our pip installs into the new venv (--python), so that venv needs no pip of its own
    pip = [sys.executable, "-m", "pip", "--python", str(python), "--disable-pip-version-check"]
    subprocess.run(
        [*pip, "install", "-q", "--no-deps", str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    probe = subprocess.run(
        [
            str(python),
            "-c",
            "import json, companion.mock_autopilot as c;"
            "print(json.dumps([c.__file__, str(c.DEFAULT_MOCK_MISSION), c.DEFAULT_MOCK_MISSION.is_file()]))",
        ],
        cwd=elsewhere,
        env=env,
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    module_file, default_mission, exists = json.loads(probe.stdout)
    assert Path(module_file).is_relative_to(env_dir), "the wheel's copy must be the one imported"
    assert Path(default_mission).is_relative_to(env_dir)
    assert exists
    sim = subprocess.run(
        [str(bin_dir / "sitl-mock"), "sim", "open_field", "--out", str(elsewhere / "run")],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert sim.returncode == 0, sim.stderr[-2000:]
    assert json.loads((elsewhere / "run" / "result.json").read_text())["outcome"] == "caught"


# -- the lean install -----------------------------------------------------------------------------

#: Run first in a child: every module of the ``sim`` extra is then absent, as in a lean install.
BLOCK_SIM_EXTRA = """
import sys

ABSENT = set(sys.argv[1].split(","))


class Absent:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in ABSENT:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


sys.meta_path.insert(0, Absent())
del sys.argv[1]
"""

IMPORT_EVERY_COMPANION_MODULE = """
import json, pkgutil, sys

before = set(sys.modules)  # whatever the interpreter's own start-up loaded is not ours
import companion

for info in pkgutil.walk_packages(companion.__path__, "companion."):
    if not info.name.endswith("__main__"):
        __import__(info.name)
third_party = {
    name.partition(".")[0]
    for name in set(sys.modules) - before
    if name.partition(".")[0] not in sys.stdlib_module_names | {"companion", "_distutils_hack"}
}
print(json.dumps(sorted(n for n in third_party if not n.startswith("_"))))
"""


def _sim_extra_modules() -> list[str]:
    """The top-level import names the ``sim`` extra's distributions provide (installed here)."""
    extra = {_name(r) for r in _pyproject()["project"]["optional-dependencies"]["sim"]}
    provided = packages_distributions()
    modules = {m for m, dists in provided.items() if extra & {_name(d) for d in dists}}
    assert {"amqtt", "matplotlib", "scipy"} <= modules, "the sim extra must be installed to test"
    return sorted(modules)


def _run_lean(code: str, *args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    script = BLOCK_SIM_EXTRA + code
    blocked = ",".join(_sim_extra_modules())
    return subprocess.run(
        [sys.executable, "-c", script, blocked, *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _closure(distributions: set[str]) -> set[str]:
    """The distributions plus everything they require (not their extras), transitively."""
    seen: set[str] = set()
    todo = list(distributions)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        try:
            reqs = requires(name) or []
        except PackageNotFoundError:
            continue  # an optional platform dependency that is not installed here
        todo += [_name(r) for r in reqs if "extra ==" not in r.replace("extra==", "extra ==")]
    return seen


def test_the_sim_extra_is_in_the_test_extra_and_not_in_the_lean_set() -> None:
    project = _pyproject()["project"]
    lean = {_name(r) for r in project["dependencies"]}
    sim = {_name(r) for r in project["optional-dependencies"]["sim"]}
    assert {"amqtt", "matplotlib", "scipy"} <= sim
    assert not lean & sim
    assert "uavtrack[sim]" in project["optional-dependencies"]["test"]


#: Imported by a lean dependency only when it happens to be installed: paho-mqtt uses PySocks if
#: present, and the test extra's selenium brings it (urllib3[socks]); a lean install has none.
OPTIONAL_IMPORTS_OF_LEAN = {"socks"}


def test_the_companion_imports_on_the_lean_dependency_set() -> None:
    done = _run_lean(IMPORT_EVERY_COMPANION_MODULE)
    assert done.returncode == 0, done.stderr[-2000:]
    lean = {_name(r) for r in _pyproject()["project"]["dependencies"]}
    allowed = _closure(lean)
    provided = packages_distributions()
    outside = {
        module: sorted(provided.get(module, ["?"]))
        for module in json.loads(done.stdout)
        if module not in OPTIONAL_IMPORTS_OF_LEAN
        and not allowed & {_name(d) for d in provided.get(module, [])}
    }
    assert outside == {}, "imported but not a runtime dependency (or one of theirs)"


@pytest.mark.parametrize(
    ("args", "hint"),
    [
        pytest.param(["--sysid", "2", "--mock"], "--mock: the embedded MQTT broker", id="mock"),
        pytest.param(
            ["--sysid", "2", "--mission", "{hungarian}", "--connect", "udpin:127.0.0.1:9"],
            "pursuers.assignment: 'hungarian' needs scipy",
            id="hungarian",
        ),
    ],
)
def test_what_needs_the_sim_extra_says_so_in_one_line_with_exit_2(
    tmp_path: Path, args: list[str], hint: str
) -> None:
    mission = tmp_path / "hungarian.toml"
    text = (ROOT / "mission_configs" / "open_field.toml").read_text(encoding="utf-8")
    mission.write_text(text.replace("[pursuers]\n", '[pursuers]\nassignment = "hungarian"\n'))
    argv = [a.format(hungarian=mission) for a in [*args, "--quiet", "--out", str(tmp_path)]]
    done = _run_lean("from companion.cli import main\nsys.exit(main(sys.argv[1:]))\n", *argv)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.strip().splitlines() == [done.stderr.strip()], "one line"
    assert hint in done.stderr
    assert "pip install 'uavtrack[sim]'" in done.stderr

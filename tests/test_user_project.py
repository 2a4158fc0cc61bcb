"""A user's own project, anywhere (issue 14.1): its programs are found beside it, the default
project ships in the package, and ``plc-runtime init`` writes one whose test passes."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest
from setuptools import find_namespace_packages

from plc_runtime.default_project import PAPER_FILE, PROJECT_FILE
from plc_runtime.project.loader import ConfigError, load

REPO = Path(__file__).resolve().parent.parent
STARTER = REPO / "plc_runtime" / "commands" / "starter"


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``plc-runtime ARGS`` in a fresh interpreter, in ``cwd`` (this checkout's code)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "plc_runtime.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def user_project(folder: Path, gain: float = 5.0) -> Path:
    """The README's FlowDemo as a user's project elsewhere: hmi_tags.yaml, programs/."""
    (folder / "programs").mkdir(parents=True)
    (folder / "programs" / "flow_demo.py").write_text(
        (STARTER / "programs" / "flow_demo.py").read_text())
    text = (STARTER / "hmi_tags.yaml").read_text()
    (folder / "hmi_tags.yaml").write_text(text.replace("gain: 5.0", f"gain: {gain}"))
    return folder / "hmi_tags.yaml"


def test_check_finds_the_programs_beside_a_project_outside_the_repo(tmp_path: Path) -> None:
    user_project(tmp_path / "elsewhere")
    done = cli("check", cwd=tmp_path / "elsewhere")
    assert done.returncode == 0, done.stderr
    assert "hmi_tags.yaml: OK: project 'flow-demo'" in done.stdout


def test_two_projects_with_a_programs_folder_each_keep_their_own_modules(tmp_path: Path) -> None:
    a = load(user_project(tmp_path / "a", gain=3.0))
    b = load(user_project(tmp_path / "b", gain=4.0))
    ca, cb = a.programs[0].cls, b.programs[0].cls
    assert ca is not cb and ca.__module__ != cb.__module__
    assert Path(sys.modules[ca.__module__].__file__ or "") == tmp_path / "a/programs/flow_demo.py"
    assert Path(sys.modules[cb.__module__].__file__ or "") == tmp_path / "b/programs/flow_demo.py"
    assert (a.programs[0].params.gain, b.programs[0].params.gain) == (3.0, 4.0)
    assert "programs" not in sys.modules or not str(
        getattr(sys.modules["programs"], "__file__", "")).startswith(str(tmp_path))


def test_a_programs_folder_imports_its_siblings_relatively(tmp_path: Path) -> None:
    progs = tmp_path / "programs"
    progs.mkdir()
    (progs / "helpers.py").write_text("LIMIT = 42.0\n")
    (progs / "limited.py").write_text(textwrap.dedent("""
        from plc_runtime.program import Program
        from .helpers import LIMIT

        class Limited(Program):
            limit = LIMIT
    """))
    (tmp_path / "p.yaml").write_text(textwrap.dedent("""
        tasks: [{name: main, interval_ms: 10, programs: [l]}]
        programs: [{name: l, class: 'limited:Limited'}]
        tags: [{name: x, type: REAL}]
    """))
    assert load(tmp_path / "p.yaml").programs[0].cls.limit == 42.0  # type: ignore[attr-defined]


def test_a_missing_program_says_where_it_looked(tmp_path: Path) -> None:
    path = user_project(tmp_path)
    (tmp_path / "programs" / "flow_demo.py").unlink()
    with pytest.raises(ConfigError) as info:
        load(path)
    (issue,) = info.value.issues
    assert "no program module 'flow_demo'" in issue.message
    assert str(tmp_path / "programs" / "flow_demo.py") in issue.message


def test_the_default_project_runs_from_any_folder(tmp_path: Path) -> None:
    done = cli("check", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert f"{PROJECT_FILE}: OK: project 'spray-robot'" in done.stdout
    before = sorted(PROJECT_FILE.parent.rglob("*"))
    done = cli("run", "--virtual", "--no-comm", "--duration", "0.5", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "stopped after 50 cycles" in done.stderr
    assert not (tmp_path / "hmi_tags.yaml").exists()
    # its retained values land in the current folder, never inside the (installed) package
    assert (tmp_path / ".plc-data").is_dir() and any((tmp_path / ".plc-data").iterdir())
    assert [p for p in sorted(PROJECT_FILE.parent.rglob("*")) if "__pycache__" not in p.parts] == [
        p for p in before if "__pycache__" not in p.parts]


def test_the_default_projects_are_one_copy_inside_the_package() -> None:
    """One source of truth: the packaged files, no second copy at the top of the checkout."""
    assert PROJECT_FILE.parent == REPO / "plc_runtime" / "default_project"
    assert load(PROJECT_FILE).programs[0].cls.__module__ == (
        "plc_runtime.default_project.programs.spray_cascade")
    assert load(PAPER_FILE).programs[0].cls.__module__ == (
        "plc_runtime.default_project.programs.paper_loop")
    copies = [p for p in REPO.rglob("*.yaml") if p.read_bytes() == PROJECT_FILE.read_bytes()]
    assert copies == [PROJECT_FILE]
    assert not (REPO / "programs").exists()


def test_the_wheel_takes_no_top_level_name_but_ours() -> None:
    """setuptools' own discovery with pyproject's settings: no ``programs``, no ``bench``."""
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = find_namespace_packages(where=str(REPO), include=cfg["packages"]["find"]["include"])
    assert {p.split(".")[0] for p in packages} == {"plc_runtime", "sim_plant"}
    assert "plc_runtime.default_project.programs" in packages
    data = cfg["package-data"]
    shipped = {f for pattern in data["plc_runtime.default_project"]
               for f in (REPO / "plc_runtime/default_project").glob(pattern)}
    assert {PROJECT_FILE, PAPER_FILE} <= shipped
    starter = {f.relative_to(STARTER).as_posix() for pattern in data["plc_runtime.commands"]
               for f in (REPO / "plc_runtime/commands").glob(pattern)
               for f in [f] if f.is_relative_to(STARTER)}
    assert starter == {"hmi_tags.yaml", "programs/flow_demo.py", "test_flow_demo.py"}


def test_init_writes_a_project_whose_test_passes_with_plain_pytest(tmp_path: Path) -> None:
    done = cli("init", "proj", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    proj = tmp_path / "proj"
    assert sorted(p.relative_to(proj).as_posix() for p in proj.rglob("*") if p.is_file()) == [
        "hmi_tags.yaml", "programs/flow_demo.py", "test_flow_demo.py"]
    assert cli("check", cwd=proj).returncode == 0
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    tests = subprocess.run([sys.executable, "-m", "pytest", "-q"], cwd=proj, env=env,
                           capture_output=True, text=True, timeout=300)
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert "2 passed" in tests.stdout


def test_init_never_overwrites(tmp_path: Path) -> None:
    (tmp_path / "hmi_tags.yaml").write_text("mine\n")
    done = cli("init", str(tmp_path), cwd=tmp_path)
    assert done.returncode == 2
    assert "would overwrite" in done.stderr and "nothing was written" in done.stderr
    assert (tmp_path / "hmi_tags.yaml").read_text() == "mine\n"
    assert not (tmp_path / "programs").exists()

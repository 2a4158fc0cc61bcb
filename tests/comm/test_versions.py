"""The runtime refuses to start on a pymodbus or asyncua it was not written against."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet

from plc_runtime.comm import versions
from plc_runtime.comm.versions import SUPPORTED, UnsupportedLibrary, library_problems
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import load, with_overrides

REPO = Path(__file__).resolve().parents[2]
DEFAULT = PROJECT_FILE


def fake(**found: str) -> object:
    """A ``version_of`` that knows only the given packages."""

    def version_of(package: str) -> str:
        try:
            return found[package]
        except KeyError:
            raise versions.metadata.PackageNotFoundError(package) from None

    return version_of


def test_the_installed_libraries_are_supported() -> None:
    assert library_problems() == []


def test_pyproject_pins_the_ranges_the_runtime_checks() -> None:
    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    pins = {Requirement(d).name: Requirement(d).specifier for d in deps}
    for need in SUPPORTED.values():
        assert pins[need.package] == SpecifierSet(need.specifier), need.package


@pytest.mark.parametrize(
    ("pymodbus", "ok"),
    [("3.16.1", True), ("3.16.7", True), ("3.16.0", False), ("3.15.4", False),
     ("3.17.0", False), ("4.0.0", False), ("3.17.0rc1", False), ("nonsense", False)],
)  # fmt: skip
def test_pymodbus_versions(pymodbus: str, ok: bool) -> None:
    got = library_problems(["modbus"], fake(pymodbus=pymodbus))  # type: ignore[arg-type]
    if ok:
        assert got == []
    else:
        assert got == [
            f"plc-runtime needs pymodbus 3.16.1 or a later 3.16.x (found {pymodbus}): the modbus "
            "server uses its internals (plc_runtime/comm/modbus/compat.py); "
            "pip install 'pymodbus==3.16.*,>=3.16.1'"
        ]


@pytest.mark.parametrize(
    ("asyncua", "ok"),
    [("2.1.0", True), ("2.1.5", True), ("2.0.9", False), ("2.2.0", False), ("1.1.8", False)],
)
def test_asyncua_versions(asyncua: str, ok: bool) -> None:
    got = library_problems(["opcua"], fake(asyncua=asyncua))  # type: ignore[arg-type]
    assert (got == []) is ok
    if not ok:
        assert got[0].startswith(f"plc-runtime needs asyncua 2.1.x (found {asyncua}): ")


def test_a_missing_library_is_named() -> None:
    got = library_problems(["modbus", "opcua"], fake(asyncua="2.1.0"))  # type: ignore[arg-type]
    assert got == [
        "plc-runtime needs pymodbus 3.16.1 or a later 3.16.x (not installed): "
        "pip install 'pymodbus==3.16.*,>=3.16.1'"
    ]


def test_only_the_libraries_of_the_servers_asked_for_are_checked() -> None:
    bad_modbus = fake(pymodbus="3.17.0", asyncua="2.1.0")
    assert library_problems(["opcua"], bad_modbus) == []  # type: ignore[arg-type]
    assert len(library_problems(["modbus", "opcua"], bad_modbus)) == 1  # type: ignore[arg-type]


def test_a_runtime_with_servers_refuses_an_unsupported_version(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from plc_runtime.runner.runtime import Runtime
    from plc_runtime.scan.clock import VirtualClock

    monkeypatch.setattr(versions, "installed_version", fake(pymodbus="3.16.1", asyncua="2.2.0"))
    cfg = with_overrides(load(DEFAULT), data_dir=tmp_path, modbus_port=0, opcua_port=0)
    with pytest.raises(UnsupportedLibrary, match=r"^plc-runtime needs asyncua 2\.1\.x \(found 2\.2\.0\)"):
        Runtime(cfg, VirtualClock(), comm=True)
    Runtime(cfg, VirtualClock(), comm=False)  # no servers, no check


# --- the command line, with an installed version faked by a dist-info folder on the path ---


def _with_fake_dist(tmp_path: Path, package: str, version: str) -> dict[str, str]:
    """The environment of a child process in which ``package`` is installed at ``version``
    (a dist-info folder ahead of site-packages on the path; the real code still imports)."""
    site = tmp_path / "fake-site"
    info = site / f"{package}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {package}\nVersion: {version}\n", encoding="utf-8"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(REPO), str(site), env.get("PYTHONPATH", "")) if p
    )
    return env


def _cli(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "plc_runtime.cli", *args],
        env=env, cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def test_run_and_check_refuse_an_unsupported_pymodbus_in_one_line(tmp_path: Path) -> None:
    env = _with_fake_dist(tmp_path, "pymodbus", "3.17.0")
    want = (
        "plc-runtime needs pymodbus 3.16.1 or a later 3.16.x (found 3.17.0): the modbus server "
        "uses its internals (plc_runtime/comm/modbus/compat.py); "
        "pip install 'pymodbus==3.16.*,>=3.16.1'"
    )
    run = _cli(env, "run", "-c", str(DEFAULT), "--data-dir", str(tmp_path / "data"),
               "--modbus-port", "0", "--opcua-port", "0", "--duration", "2")  # fmt: skip
    assert run.returncode == 1, run.stderr
    assert run.stderr.splitlines() == [want]  # nothing started, nothing else said
    assert not (tmp_path / "data").exists()
    check = _cli(env, "check", str(DEFAULT))  # the project is checked, then the libraries
    assert check.returncode == 1, check.stderr
    assert check.stderr.splitlines()[-1] == want and "OK" not in check.stdout


def test_run_without_servers_does_not_need_their_libraries(tmp_path: Path) -> None:
    env = _with_fake_dist(tmp_path, "asyncua", "2.2.0")
    run = _cli(env, "run", "-c", str(DEFAULT), "--data-dir", str(tmp_path / "data"),
               "--no-comm", "--virtual", "--duration", "0.1")  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "plc-runtime needs" not in run.stderr

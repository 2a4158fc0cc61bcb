"""The versions of pymodbus and asyncua the comm servers are written against.

Both servers reach into library internals (``modbus/compat.py``, ``opcua/compat.py``), which
a minor release may move. ``pyproject.toml`` pins the same ranges; this module refuses to
start on another version, which a pip install that ignored the pins, or a hand upgrade,
can bring in. It reads only the installed metadata: nothing imports the libraries here.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import metadata

from packaging.specifiers import SpecifierSet
from packaging.version import InvalidVersion, Version

__all__ = [
    "SUPPORTED",
    "UnsupportedLibrary",
    "check_libraries",
    "installed_version",
    "library_problems",
]


@dataclass(frozen=True)
class Supported:
    package: str
    specifier: str  # as in pyproject.toml
    shown: str  # what the message says is needed
    seam: str  # the module that holds the internals used


SUPPORTED: dict[str, Supported] = {
    # 3.16.0 was yanked for a regression; 3.17 may move the handler internals
    "modbus": Supported(
        "pymodbus",
        "==3.16.*,>=3.16.1",
        "3.16.1 or a later 3.16.x",
        "plc_runtime/comm/modbus/compat.py",
    ),
    "opcua": Supported("asyncua", "==2.1.*", "2.1.x", "plc_runtime/comm/opcua/compat.py"),
}


def installed_version(package: str) -> str:
    """The installed version of a distribution (``PackageNotFoundError`` if there is none)."""
    return metadata.version(package)


class UnsupportedLibrary(RuntimeError):
    """A comm library is missing or of a version the comm servers were not written for."""


def library_problems(
    servers: Iterable[str] = SUPPORTED,
    version_of: Callable[[str], str] | None = None,
) -> list[str]:
    """One line per library of ``servers`` (names of ``SUPPORTED``) that is missing or of an
    unsupported version; empty when all is well. ``version_of`` defaults to
    ``installed_version``."""
    version_of = version_of or installed_version
    problems: list[str] = []
    for server in servers:
        need = SUPPORTED[server]
        try:
            found = version_of(need.package)
        except metadata.PackageNotFoundError:
            problems.append(
                f"plc-runtime needs {need.package} {need.shown} (not installed): "
                f"pip install '{need.package}{need.specifier}'"
            )
            continue
        try:
            ok = Version(found) in SpecifierSet(need.specifier)
        except InvalidVersion:
            ok = False
        if not ok:
            problems.append(
                f"plc-runtime needs {need.package} {need.shown} (found {found}): the "
                f"{server} server uses its internals ({need.seam}); "
                f"pip install '{need.package}{need.specifier}'"
            )
    return problems


def check_libraries(
    servers: Iterable[str] = SUPPORTED,
    version_of: Callable[[str], str] | None = None,
) -> None:
    """Raise ``UnsupportedLibrary`` (one line per library) unless every library of
    ``servers`` is of a supported version."""
    problems = library_problems(servers, version_of)
    if problems:
        raise UnsupportedLibrary("\n".join(problems))

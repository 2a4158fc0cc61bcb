"""Where the module of a program named ``module:Class`` is found.

In this order:

1. ``programs/<module>.py`` (or a package ``programs/<module>/``) beside the project file:
   a project carries its own programs, wherever its folder is;
2. an importable module of that name (an installed package, or a folder on ``sys.path``);
3. ``<module>.py`` beside the project file itself.

A project's ``programs/`` folder is imported as a package of its own, under a name made
from the folder's path (``plc_project_programs_<hash>``), so that two projects whose folders
are both called ``programs`` never take each other's modules, and no top-level name is
taken from the user's environment. Modules in it import each other relatively
(``from .helpers import x``). A ``programs/`` folder that is already an importable package
(the default project's, ``plc_runtime.default_project.programs``) keeps its own name, so the
classes a test imports are the ones the engine runs.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.machinery
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["find_program_module", "programs_package"]

PROGRAMS_DIR = "programs"


def find_program_module(module_name: str, project_dir: Path | None) -> ModuleType:
    """The module of ``module:Class``, looked up as the module docstring says. Raises
    LookupError with a sentence saying where it looked, or why an import failed."""
    tried = []
    rel = Path(*module_name.split("."))
    if project_dir is not None:
        folder = project_dir / PROGRAMS_DIR
        if _has_module(folder, rel):
            package = programs_package(folder)
            return _import(f"{package}.{module_name}", shown=str(folder / rel))
        tried.append(f"{folder / rel}.py")
    tried.append(f"an installed module '{module_name}'")
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name is None or not module_name.startswith(exc.name):
            raise LookupError(f"importing '{module_name}' failed: {exc}") from exc
    if project_dir is not None:
        tried.append(f"{project_dir / rel}.py")
        if _has_module(project_dir, rel):
            sys.path.insert(0, str(project_dir))
            try:
                return _import(module_name, shown=str(project_dir / rel))
            finally:
                sys.path.remove(str(project_dir))
    raise LookupError(f"no program module '{module_name}' (looked for {', '.join(tried)})")


def programs_package(folder: Path) -> str:
    """The package name under which a project's ``programs/`` folder is imported (made and
    registered in ``sys.modules`` on first use)."""
    folder = folder.resolve()
    own = _importable_name(folder)
    if own is not None:
        return own
    name = "plc_project_programs_" + hashlib.sha256(str(folder).encode()).hexdigest()[:12]
    if name in sys.modules:
        return name
    init = folder / "__init__.py"
    if init.is_file():
        spec = importlib.util.spec_from_file_location(
            name, init, submodule_search_locations=[str(folder)]
        )
        assert spec is not None and spec.loader is not None
    else:  # a folder of modules, like a namespace package
        spec = importlib.machinery.ModuleSpec(name, None, is_package=True)
        spec.submodule_search_locations = [str(folder)]
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        if spec.loader is not None:
            spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return name


def _has_module(folder: Path, rel: Path) -> bool:
    return (folder / rel).with_suffix(".py").is_file() or (folder / rel / "__init__.py").is_file()


def _import(name: str, shown: str) -> ModuleType:
    importlib.invalidate_caches()  # a file written since the folder was last listed
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        raise LookupError(f"importing '{shown}' failed: {exc}") from exc


def _importable_name(folder: Path) -> str | None:
    """The dotted name under which ``folder`` is already importable as a package, if any."""
    if not (folder / "__init__.py").is_file():
        return None
    parts = [folder.name]
    parent = folder.parent
    while (parent / "__init__.py").is_file():
        parts.insert(0, parent.name)
        parent = parent.parent
    if not all(p.isidentifier() for p in parts):
        return None
    dotted = ".".join(parts)
    try:
        spec = importlib.util.find_spec(dotted)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    here = {Path(p).resolve() for p in spec.submodule_search_locations}
    return dotted if folder in here else None

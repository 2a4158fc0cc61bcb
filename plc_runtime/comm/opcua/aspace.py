"""A cache of asyncua's standard address space, so the OPC UA server starts in a fraction
of a second instead of two.

asyncua builds the ~27 000 nodes of the standard address space from generated Python code
at every start (about 2 s on a small machine, most of ``plc-runtime run``'s start-up). It
can instead read them lazily from a ``shelve`` file, but its own check looks only for the
file names of some dbm flavours, and it does not tell a half-written or stale file from a
good one. Here the shelf is built once per asyncua and Python version in a cache folder,
in a temporary folder renamed into place (so concurrent first starts do not clash), with a
manifest of sha256 sums that is checked at every load. A missing, stale or damaged cache is
rebuilt (with a warning when it was damaged), never used.

Folder: ``$PLC_RUNTIME_CACHE_DIR`` if set (``off`` turns the cache off), else
``$XDG_CACHE_HOME/plc-runtime``, else ``~/.cache/plc-runtime``.

The shelf holds pickles. It is read only from that folder, which belongs to the user who
runs the runtime, the same trust as the installed packages themselves (SECURITY.md).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import asyncua

from . import compat

__all__ = ["CACHE_ENV", "build_cache", "cache_dir", "close_cache", "load_cache"]

log = logging.getLogger(__name__)

CACHE_ENV = "PLC_RUNTIME_CACHE_DIR"
MANIFEST = "manifest.json"
SHELF = "aspace"
_FORMAT = 1  # bump when the layout of the cache changes


def _version_tag() -> str:
    py = f"{sys.version_info.major}{sys.version_info.minor}"
    return f"asyncua-{asyncua.__version__}-py{py}-v{_FORMAT}"


def cache_dir(env: dict[str, str] | None = None) -> Path | None:
    """The folder of the cache for this asyncua and Python, or None when turned off."""
    env = dict(os.environ) if env is None else env
    root = env.get(CACHE_ENV, "")
    if root.strip().lower() == "off":
        return None
    if root:
        base = Path(root)
    elif env.get("XDG_CACHE_HOME"):
        base = Path(env["XDG_CACHE_HOME"]) / "plc-runtime"
    else:
        base = Path.home() / ".cache" / "plc-runtime"
    return base / _version_tag()


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _shelf_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.name != MANIFEST and p.is_file())


def _verify(folder: Path) -> str | None:
    """None if the cache in ``folder`` is complete and intact, else what is wrong."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        files = manifest["files"]
        if manifest.get("version") != _version_tag():
            return f"made for {manifest.get('version')!r}, not {_version_tag()!r}"
        present = {p.name for p in _shelf_files(folder)}
        if present != set(files):
            return f"files {sorted(present)} do not match the manifest {sorted(files)}"
        for name, digest in files.items():
            if _sha256(folder / name) != digest:
                return f"{name} does not match its checksum"
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        return f"unreadable manifest ({exc})"
    return None


def load_cache(aspace: Any, folder: Path) -> bool:
    """Point ``aspace`` (an asyncua AddressSpace) at the cached shelf in ``folder``.

    Returns False (and changes nothing) when there is no usable cache; a damaged one is
    removed, so the next build replaces it.
    """
    if not (folder / MANIFEST).is_file():
        return False
    problem = _verify(folder)
    if problem is not None:
        log.warning("OPC UA address space cache %s is damaged (%s); rebuilding it", folder, problem)
        shutil.rmtree(folder, ignore_errors=True)
        return False
    try:
        aspace.load_aspace_shelf(folder / SHELF)
    except Exception as exc:  # a dbm the manifest cannot catch: fall back to building
        log.warning(
            "OPC UA address space cache %s cannot be opened (%s); rebuilding it", folder, exc
        )
        shutil.rmtree(folder, ignore_errors=True)
        return False
    return True


def close_cache(aspace: Any) -> None:
    """Close the shelf an address space was loaded from (its file handles), if any."""
    source = compat.shelf_of(aspace)
    if source is not None:
        with contextlib.suppress(Exception):
            source.close()


def build_cache(aspace: Any, folder: Path) -> bool:
    """Write the nodes now in ``aspace`` (the standard address space, just built) to a
    new cache in ``folder``. Safe against another process doing the same: the cache is
    written in a temporary folder and renamed into place; the first one wins. Returns
    whether a cache is in place afterwards. A failure (read-only disk, ...) is logged and
    costs only the speed-up."""
    tmp: Path | None = None
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=folder.parent))
        aspace.make_aspace_shelf(tmp / SHELF)
        files = {p.name: _sha256(p) for p in _shelf_files(tmp)}
        manifest = {"version": _version_tag(), "files": files}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1), encoding="utf-8")
        for p in tmp.iterdir():
            with p.open("rb") as f:
                os.fsync(f.fileno())
        try:
            os.rename(tmp, folder)
        except OSError:  # another process got there first (or a damaged one is in the way)
            if _verify(folder) is not None:
                shutil.rmtree(folder, ignore_errors=True)
                os.rename(tmp, folder)
        return True
    except OSError as exc:
        log.warning("OPC UA address space cache not written to %s: %s", folder, exc)
        return False
    finally:
        if tmp is not None:  # gone after a rename; left over when another cache won
            shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    """``python -m plc_runtime.comm.opcua.aspace``: build the cache now (a container image
    does this at build time, so its first start is as fast as the others)."""
    import asyncio

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    logging.getLogger("asyncua").setLevel(logging.WARNING)
    folder = cache_dir()
    if folder is None:
        log.error("the cache is turned off (%s=off)", CACHE_ENV)
        return 1
    probe = compat.new_internal_server()
    aspace = compat.address_space(probe)
    if load_cache(aspace, folder):
        close_cache(aspace)
        log.info("address space cache in %s is in place and intact", folder)
        return 0
    asyncio.run(probe.load_standard_address_space(None))
    if not build_cache(aspace, folder):
        return 1
    log.info("address space cache written to %s", folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())

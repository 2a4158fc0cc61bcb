"""The cache of asyncua's standard address space (plc_runtime.comm.opcua.aspace).

The reference is the address space asyncua builds itself: nodes loaded from the cache must
carry the same attributes and references. A damaged or stale cache must never be used.
"""

from __future__ import annotations

import json
import logging
import random
import threading
from pathlib import Path

import pytest
from asyncua.server.address_space import AddressSpace
from asyncua.server.internal_server import InternalServer

from plc_runtime.comm.opcua import aspace as opcua_aspace
from plc_runtime.comm.opcua.aspace import (
    CACHE_ENV,
    MANIFEST,
    build_cache,
    cache_dir,
    close_cache,
    load_cache,
)


def test_cache_dir_follows_the_environment(tmp_path: Path) -> None:
    tag = cache_dir({CACHE_ENV: str(tmp_path)})
    assert tag is not None and tag.parent == tmp_path
    assert tag.name.startswith("asyncua-")
    assert cache_dir({CACHE_ENV: "off"}) is None
    assert cache_dir({CACHE_ENV: " OFF "}) is None
    xdg = cache_dir({"XDG_CACHE_HOME": str(tmp_path / "x")})
    assert xdg is not None and xdg.parent == tmp_path / "x" / "plc-runtime"
    home = cache_dir({})
    assert home is not None and home.parent == Path.home() / ".cache" / "plc-runtime"


async def _standard() -> InternalServer:
    iserver = InternalServer()
    # asyncua's own build, bypassing any cache: the reference
    await InternalServer.load_standard_address_space(iserver, None)
    return iserver


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[AddressSpace, Path]:
    import asyncio

    iserver = asyncio.run(_standard())
    folder = tmp_path_factory.mktemp("cache") / "aspace-cache"
    assert build_cache(iserver.aspace, folder)
    return iserver.aspace, folder


def _view(aspace: AddressSpace, nodeid: object) -> tuple[dict[object, object], list[object]]:
    nd = aspace[nodeid]
    attrs = {k: v.value.Value for k, v in nd.attributes.items()}
    return attrs, list(nd.references)


def test_loaded_nodes_equal_the_built_ones(built: tuple[AddressSpace, Path]) -> None:
    reference, folder = built
    keys = list(reference.keys())
    assert len(keys) > 5_000  # the whole standard address space (6174 nodes in asyncua 2.1)
    loaded = AddressSpace()
    assert load_cache(loaded, folder)
    try:
        for nodeid in random.Random(7).sample(keys, 600):
            assert nodeid in loaded
            assert _view(loaded, nodeid) == _view(reference, nodeid), nodeid
    finally:
        close_cache(loaded)


def test_a_damaged_cache_is_removed_not_used(
    built: tuple[AddressSpace, Path], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    _, good = built
    folder = tmp_path / "copy"
    import shutil

    shutil.copytree(good, folder)
    data = max((p for p in folder.iterdir() if p.name != MANIFEST), key=lambda p: p.stat().st_size)
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data.write_bytes(bytes(raw))
    loaded = AddressSpace()
    with caplog.at_level(logging.WARNING):
        assert not load_cache(loaded, folder)
    assert "does not match its checksum" in caplog.text
    assert not folder.exists()
    assert len(list(loaded.keys())) == 0  # nothing loaded


def test_a_cache_of_another_version_is_not_used(
    built: tuple[AddressSpace, Path], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    _, good = built
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(good, folder)
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["version"] = "asyncua-0.0.1-py30-v1"
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with caplog.at_level(logging.WARNING):
        assert not load_cache(AddressSpace(), folder)
    assert "made for 'asyncua-0.0.1-py30-v1'" in caplog.text


def test_no_manifest_means_no_cache(built: tuple[AddressSpace, Path], tmp_path: Path) -> None:
    _, good = built
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(good, folder)
    (folder / MANIFEST).unlink()  # a build that died before its last step
    assert not load_cache(AddressSpace(), folder)


def test_concurrent_builders_leave_one_good_cache(
    built: tuple[AddressSpace, Path], tmp_path: Path
) -> None:
    reference, _ = built
    folder = tmp_path / "shared"
    results: list[bool] = []
    threads = [
        threading.Thread(target=lambda: results.append(build_cache(reference, folder)))
        for _ in range(2)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [True, True]
    assert opcua_aspace._verify(folder) is None
    assert [p.name for p in tmp_path.iterdir()] == ["shared"]  # no temporary folder left
    loaded = AddressSpace()
    assert load_cache(loaded, folder)
    close_cache(loaded)


def test_an_unwritable_cache_folder_costs_only_the_speed_up(
    built: tuple[AddressSpace, Path], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    reference, _ = built
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with caplog.at_level(logging.WARNING):
        assert not build_cache(reference, blocker / "cache")
    assert "not written" in caplog.text


async def test_the_server_uses_the_cache_on_its_second_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from plc_runtime.comm.opcua import compat
    from plc_runtime.comm.opcua.access import PlcUserManager
    from plc_runtime.comm.opcua.session import PlcInternalServer

    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    first = PlcInternalServer(PlcUserManager((), "read"))
    await first.load_standard_address_space()
    folder = cache_dir()
    assert folder is not None and opcua_aspace._verify(folder) is None
    assert compat.shelf_of(first.aspace) is None  # built in memory
    second = PlcInternalServer(PlcUserManager((), "read"))
    await second.load_standard_address_space()
    try:
        assert compat.shelf_of(second.aspace) is not None  # read from the shelf
        some = random.Random(3).sample(list(first.aspace.keys()), 100)
        for nodeid in some:
            assert _view(second.aspace, nodeid) == _view(first.aspace, nodeid)
    finally:
        close_cache(second.aspace)
    monkeypatch.setenv(CACHE_ENV, "off")
    third = PlcInternalServer(PlcUserManager((), "read"))
    await third.load_standard_address_space()
    assert compat.shelf_of(third.aspace) is None

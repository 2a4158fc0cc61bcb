"""OPC UA abuse: bad writes, clients that vanish mid-request, 100 sessions dropped three ways.

The server runs as in production on its own thread and loop (``opcua_support.running``),
the engine on the virtual clock (a write is applied only when the test steps it). Real
clients are asyncua clients in processes of their own (``opcua_client_worker``,
``opcua_storm``); raw clients (``opcua_raw``) are plain sockets in the test process. What a
bad write must answer comes from the OPC UA specification (Part 4, Write service results)
and the test project's declarations.
"""

from __future__ import annotations

import contextlib
import math
import random
import struct
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from plc_runtime.comm.opcua import compat
from plc_runtime.comm.passwords import hash_password
from plc_runtime.project.loader import PlcConfig
from tests.comm.opcua_client_worker import ClientProcess
from tests.comm.opcua_support import RunningServer, project, running
from tests.hardening.opcua_raw import RawChannel, hello
from tests.hardening.opcua_storm import Storm

USERS = {"vera": ("viewer", "vera-pass-1"), "otto": ("operator", "otto-pass-1")}
SHORT_TIMEOUT_MS = 5000  # the shortest session timeout the server grants (asyncua's floor)

# (user, [(tag, value, VariantType)], status of each item); None: anonymous
BAD_WRITES: list[tuple[str | None, list[tuple[str, Any, str]], list[str]]] = [
    ("otto", [("t.real_rw", 3.0, "Double")], ["BadTypeMismatch"]),  # REAL is Float
    ("otto", [("t.int_rw", 3, "Int32")], ["BadTypeMismatch"]),  # INT is Int16
    ("otto", [("t.bool_rw", 1, "Byte")], ["BadTypeMismatch"]),
    ("otto", [("t.real_rw", 10.5, "Float")], ["BadOutOfRange"]),  # range 0..10
    ("otto", [("t.real_rw", math.nan, "Float")], ["BadOutOfRange"]),
    ("otto", [("t.real_rw", math.inf, "Float")], ["BadOutOfRange"]),
    ("otto", [("t.int_rw", -101, "Int16")], ["BadOutOfRange"]),  # range -100..100
    ("otto", [("t.time_rw", 60_001, "Int32")], ["BadOutOfRange"]),  # range 0..60000 ms
    ("otto", [("t.real_ro", 1.0, "Float")], ["BadNotWritable"]),  # access: read
    ("otto", [("t.real_rw/EURange", 1.0, "Float")], ["BadNotWritable"]),  # a property
    ("otto", [("no.such.tag", 1.0, "Float")], ["BadNodeIdUnknown"]),
    ("otto", [("plc.cmd_stop", True, "Boolean")], ["BadUserAccessDenied"]),  # engineer's
    ("vera", [("t.real_rw", 3.0, "Float")], ["BadUserAccessDenied"]),  # a viewer
    (None, [("t.real_rw", 3.0, "Float")], ["BadUserAccessDenied"]),  # anonymous
    # one bad item refuses the whole request: the good ones answer BadRequestNotAllowed
    ("otto", [("t.real_rw", 7.0, "Float"), ("t.int_rw", 500, "Int16"),
              ("t.bool_rw", True, "Boolean")],
     ["BadRequestNotAllowed", "BadOutOfRange", "BadRequestNotAllowed"]),
    ("otto", [("t.dint_rw", 12, "Int32"), ("t.udint_rw", 5, "UInt32"),
              ("t.real_ro", 1.0, "Float")],
     ["BadRequestNotAllowed", "BadRequestNotAllowed", "BadNotWritable"]),
    ("otto", [("t.lreal_rw", 1.0, "Double"), ("t.word_rw", 7, "Int32")],
     ["BadRequestNotAllowed", "BadTypeMismatch"]),
]


def wait_for(pred: Callable[[], bool], timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def user_values(cfg: PlcConfig, rs: RunningServer) -> dict[str, object]:
    snap = rs.engine.snapshot()
    return {t.name: snap[t.name] for t in cfg.tags if not t.system}


def counts(rs: RunningServer) -> tuple[int, int, int]:
    """(external sessions, TCP connections, subscriptions) as asyncua holds them."""

    async def read() -> tuple[int, int, int]:
        server = rs.server.server
        assert server is not None
        return (compat.external_session_count(server), compat.open_connections(server),
                compat.subscription_count(server))

    result: tuple[int, int, int] = rs.on_loop(read())
    return result


def login(client: ClientProcess, rs: RunningServer, user: str | None) -> None:
    if user is None:
        client.run("connect", rs.url)
    else:
        client.run("connect", rs.url, user, USERS[user][1])


def bad_writes(client: ClientProcess, rs: RunningServer, who: set[str | None]) -> None:
    """Every bad write of ``BAD_WRITES`` made by a user in ``who``, with its exact answer."""
    for user, items, codes in BAD_WRITES:
        if user in who:
            got = client.run("write", [(f"ns={rs.server.ns};s={t}", v, vt) for t, v, vt in items])
            assert got == codes, (user, items)


@pytest.fixture(scope="module")
def rs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningServer]:
    users = [(n, role, hash_password(pw, n=2**10)) for n, (role, pw) in USERS.items()]
    with running(project(tmp_path_factory.mktemp("abuse"), users=users)) as server:
        server.step()
        yield server


def raw_abuse(rs: RunningServer, rng: random.Random) -> list[RawChannel]:
    """Clients that stop in the middle of a message, or send what no client sends.

    Returns the connections left open (a Hello and nothing more), for the caller to close.
    """
    port, url = rs.server.port, rs.url
    # a Hello cut short, then gone (FIN, or a reset)
    for cut in (1, 5, 8, 20):
        c = RawChannel(port)
        c.send(hello(url)[:cut])
        c.close(reset=cut % 2 == 0)
    # a channel opened, then an OpenSecureChannel cut short
    c = RawChannel(port)
    c.send(hello(url))
    assert c.recv_chunk()[:3] == b"ACK"
    c.send(c.open_request()[:30])
    c.close()
    # a channel, then a CreateSession cut in the middle
    for reset in (False, True):
        c = RawChannel(port)
        c.open_channel(url)
        msg = c.create_session(url)
        c.send(msg[: len(msg) // 2])
        c.close(reset=reset)
    # a session created and never activated, then the socket closed
    c = RawChannel(port)
    c.open_channel(url)
    c.send(c.create_session(url))
    assert c.recv_chunk()[:3] == b"MSG"
    c.close()
    # chunks that announce more than the receive buffer: closed before they are buffered
    for kind, size in ((b"HELF", 0x7FFF_FFF0), (b"MSGF", 70_000), (b"HELF", 65_536)):
        c = RawChannel(port)
        c.send(kind + struct.pack("<I", size))
        with contextlib.suppress(OSError):  # closed under our feet: what should happen
            for _ in range(64):  # 4 MiB that the server must not keep
                c.send(b"\0" * 65536)
        assert c.closed_by_server(5.0), (kind, size)
        c.close()
    # a header smaller than a header, an unknown message type, random bytes
    for data in (b"HELF" + struct.pack("<I", 4), b"XYZF" + struct.pack("<I", 16) + bytes(8)):
        c = RawChannel(port)
        c.send(data)
        assert c.closed_by_server(5.0), data
        c.close()
    for _ in range(5):
        c = RawChannel(port)
        with contextlib.suppress(OSError):
            c.send(rng.randbytes(rng.randrange(1, 3000)))
        c.close(reset=True)
    # connections that said Hello and then nothing (left open through the storm)
    idle = []
    for _ in range(3):
        c = RawChannel(port)
        c.send(hello(url))
        assert c.recv_chunk()[:3] == b"ACK"
        idle.append(c)
    return idle


@pytest.mark.slow
def test_abuse_leaves_the_server_serving_and_the_tags_unchanged(rs: RunningServer) -> None:
    cfg = rs.cfg
    ns = rs.server.ns
    tag_ids = [f"ns={ns};s={t.name}" for t in cfg.tags if not t.system]
    rs.step()
    before = user_values(cfg, rs)
    base_sessions, base_conns, base_subs = counts(rs)
    assert base_sessions == 0 and base_conns == 0

    operator = ClientProcess()
    try:
        # every bad-write class, for each kind of user
        for user in ("vera", None, "otto"):
            login(operator, rs, user)
            bad_writes(operator, rs, {user})
        rs.step()
        assert user_values(cfg, rs) == before

        idle = raw_abuse(rs, random.Random(61))

        # 100 sessions: 35 closed properly, 30 reset, 35 killed with their process (two of
        # them in the middle of a big browse and a 2000-item subscription)
        closing = Storm(rs.url, 35, "close", tag_ids, 3_600_000)
        dropping = Storm(rs.url, 30, "drop", tag_ids, SHORT_TIMEOUT_MS)
        killed = Storm(rs.url, 35, "kill", tag_ids, SHORT_TIMEOUT_MS)
        try:
            n_close, revised = closing.expect("up")
            n_drop, _ = dropping.expect("up")
            n_kill, _ = killed.expect("up")
            assert n_close + n_drop + n_kill == 100
            # a client asking for an hour gets the server's cap (a PLC's short timeout)
            assert set(revised) == {30_000.0}
            assert counts(rs)[0] == 100 + 1  # the storms' sessions, and the operator's
            for storm in (closing, dropping, killed):
                storm.go()
            killed.expect("busy")
            killed.kill()
            assert killed.last_words() is None  # killed before the browse or subscription ended
            closing.expect("done")
            dropping.expect("done")
            # the bad writes keep their answers while all this goes on
            bad_writes(operator, rs, {"otto"})
        finally:
            for s in (closing, dropping, killed):
                s.kill()
                s.close()
        for c in idle:
            c.close()

        # every session, connection and subscription of the storms goes away: at once for
        # the closed ones, after the 5 s session timeout for dropped ones with subscriptions
        wait_for(lambda: counts(rs) == (1, 1, base_subs), 20,
                 "the sessions of the storms to be closed")

        # the server keeps serving: a fresh client reads and subscribes
        fresh = ClientProcess()
        try:
            fresh.run("connect", rs.url)
            value, status, _src, vtype = fresh.run("read", f"ns={ns};s=t.real_rw")
            assert (value, status, vtype) == (pytest.approx(before["t.real_rw"]), "Good",
                                              "Float")
            assert fresh.run("subscribe", [f"ns={ns};s=sensor.pressure"], 20) == 1
            rs.step()
            assert user_values(cfg, rs) == before  # nothing the abuse did reached a tag
            rs.plant.pressure = 3.25
            rs.step()
            seen = fresh.run("changes", f"ns={ns};s=sensor.pressure", 3.25)
            assert any(v == 3.25 for _n, v, _s, _t in seen)
            fresh.run("disconnect")
        finally:
            fresh.close()
    finally:
        rs.plant.pressure = 2.0
        operator.close()
    wait_for(lambda: counts(rs)[:2] == (0, 0), 10, "the last clients to leave")

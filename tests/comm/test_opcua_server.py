"""The OPC UA server end to end: an asyncua client in its own process against the server.

Expected values come from the OPC UA specification (DataType ids of Part 6, AccessLevel bits
of Part 3, the UNECE code packing of Part 8) and from the test project, never from the
server's own tables.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path

import pytest

from plc_runtime.comm.passwords import hash_password
from tests.comm.opcua_client_worker import ClientError, ClientProcess
from tests.comm.opcua_support import RunningServer, project, running

# OPC UA Part 6 built-in type ids and Part 3 AccessLevel bits
BOOLEAN, INT16, UINT16, INT32, UINT32, FLOAT, DOUBLE = 1, 4, 5, 6, 7, 10, 11
READ, WRITE, HISTORY = 1, 2, 4
ANALOG_ITEM_TYPE, BASE_DATA_VARIABLE_TYPE = 2368, 63
CEFACT = "http://www.opcfoundation.org/UA/units/un/cefact"

USERS = {
    "vera": ("viewer", "vera-pass-1"),
    "otto": ("operator", "otto-pass-1"),
    "erik": ("engineer", "erik-pass-1"),
}


def unece_id(code: str) -> int:
    """UnitId of a UNECE common code: its ASCII bytes read as a big-endian integer."""
    return int.from_bytes(code.encode("ascii"), "big")


@pytest.fixture(scope="module")
def rs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningServer]:
    users = [(n, role, hash_password(pw, n=2**10)) for n, (role, pw) in USERS.items()]
    cfg = project(tmp_path_factory.mktemp("opcua"), users=users)
    with running(cfg) as server:
        yield server


@pytest.fixture(scope="module")
def client() -> Iterator[ClientProcess]:
    proc = ClientProcess()
    yield proc
    proc.close()


def login(client: ClientProcess, rs: RunningServer, user: str | None = None) -> None:
    if user is None:
        client.run("connect", rs.url)
    else:
        client.run("connect", rs.url, user, USERS[user][1])


# --- the information model ---------------------------------------------------------------


def test_namespace_and_plc_object(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs)
    assert client.run("namespace_index", "urn:plc-runtime:opcua-test") == rs.server.ns == 2
    names = {name: nid for name, nid, _cls in client.run("browse", "i=85")}
    assert names["PLC"] == "ns=2;s=/PLC"
    children = {name: (nid, cls) for name, nid, cls in client.run("browse", "ns=2;s=/PLC")}
    for method in ("Run", "Stop", "ResetFault"):
        assert children[method] == (f"ns=2;s=/PLC/{method}", "Method")
    # folders from the tag paths (dotted names, or opcua.path) and the programs
    for folder in ("t", "sensor", "pid1", "plc", "task", "Area1", "Programs"):
        assert children[folder] == (f"ns=2;s=/PLC/{folder}", "Object")


def test_tag_folders_hold_tags_with_name_node_ids(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs)
    t = {name: nid for name, nid, _c in client.run("browse", "ns=2;s=/PLC/t")}
    for leaf in (
        "bool_rw",
        "int_rw",
        "dint_rw",
        "uint_rw",
        "udint_rw",
        "word_rw",
        "dword_rw",
        "real_rw",
        "lreal_rw",
        "time_rw",
        "real_ro",
        "rate",
    ):
        assert t[leaf] == f"ns=2;s=t.{leaf}"
    assert "moved" not in t  # it has its own opcua.path
    assert client.run("browse", "ns=2;s=/PLC/Area1") == [("Moved", "ns=2;s=t.moved", "Variable")]
    path = ["0:Objects", "2:PLC", "2:task", "2:main", "2:scan_time_ms"]
    assert client.run("translate", path) == "ns=2;s=task.main.scan_time_ms"


@pytest.mark.parametrize(
    ("tag", "dtype", "access"),
    [
        ("t.bool_rw", BOOLEAN, READ | WRITE),
        ("t.int_rw", INT16, READ | WRITE),
        ("t.dint_rw", INT32, READ | WRITE),
        ("t.uint_rw", UINT16, READ | WRITE),
        ("t.udint_rw", UINT32, READ | WRITE),
        ("t.word_rw", UINT16, READ | WRITE),
        ("t.dword_rw", UINT32, READ | WRITE),
        ("t.real_rw", FLOAT, READ | WRITE | HISTORY),
        ("t.lreal_rw", DOUBLE, READ | WRITE),
        ("t.time_rw", INT32, READ | WRITE),
        ("t.real_ro", FLOAT, READ),
        ("sensor.pressure", FLOAT, READ | HISTORY),
        ("plc.cycle_count", UINT32, READ),
    ],
)
def test_variable_attributes(
    rs: RunningServer, client: ClientProcess, tag: str, dtype: int, access: int
) -> None:
    login(client, rs, "erik")  # the engineer may do all that a tag allows
    a = client.run("attributes", f"ns=2;s={tag}")
    assert a["node_class"] == "Variable"
    assert a["data_type"] == dtype
    assert a["access_level"] == access
    assert a["user_access_level"] == access
    assert a["historizing"] is bool(access & HISTORY)
    assert a["value_rank"] == -1
    assert a["description"] == rs.cfg.tag(tag).description
    assert a["browse_name"] == a["display_name"] == tag.rsplit(".", 1)[-1]


@pytest.mark.parametrize(
    ("tag", "rng", "unit"),
    [
        ("t.real_rw", (0.0, 10.0), ("BAR", "bar")),
        ("t.lreal_rw", (0.0, 12.0), ("L2", "l/min")),
        ("t.int_rw", (-100.0, 100.0), ("P1", "%")),
        ("t.real_ro", (0.0, 20.0), ("KMH", "km/h")),
        ("pid1.ti", (-3.4028234663852886e38, 3.4028234663852886e38), ("SEC", "s")),
        ("t.time_rw", (0.0, 60000.0), ("C26", "ms")),  # TIME: milliseconds
    ],
)
def test_analog_items_have_eurange_and_units(
    rs: RunningServer,
    client: ClientProcess,
    tag: str,
    rng: tuple[float, float],
    unit: tuple[str, str],
) -> None:
    login(client, rs)
    assert client.run("attributes", f"ns=2;s={tag}")["type_definition"] == ANALOG_ITEM_TYPE
    value, status, _src, _vt = client.run("read", f"ns=2;s={tag}/EURange")
    assert status == "Good" and value == rng
    (uri, unit_id, display, _desc), status, _src, _vt = client.run(
        "read", f"ns=2;s={tag}/EngineeringUnits"
    )
    assert (uri, unit_id, display) == (CEFACT, unece_id(unit[0]), unit[1])


def test_unit_without_unece_code_and_non_analog_tags(
    rs: RunningServer, client: ClientProcess
) -> None:
    login(client, rs)
    (uri, unit_id, display, _d), _s, _t, _v = client.run("read", "ns=2;s=t.rate/EngineeringUnits")
    assert (uri, unit_id, display) == (CEFACT, -1, "L/ha")  # Part 8: -1 = no code
    for tag in ("t.bool_rw", "t.word_rw", "pid1.state"):
        a = client.run("attributes", f"ns=2;s={tag}")
        assert a["type_definition"] == BASE_DATA_VARIABLE_TYPE
        assert client.run("read", f"ns=2;s={tag}/EURange")[1] == "BadNodeIdUnknown"


def test_a_range_without_a_unit_has_eurange_and_no_engineering_units(
    rs: RunningServer, client: ClientProcess
) -> None:
    """pid1.mode: range [0, 4], no unit (the README says so: EngineeringUnits only with a
    declared unit)."""
    login(client, rs)
    assert client.run("attributes", "ns=2;s=pid1.mode")["type_definition"] == ANALOG_ITEM_TYPE
    value, status, _src, _vt = client.run("read", "ns=2;s=pid1.mode/EURange")
    assert (value, status) == ((0.0, 4.0), "Good")
    assert client.run("read", "ns=2;s=pid1.mode/EngineeringUnits")[1] == "BadNodeIdUnknown"


def test_programs_and_function_block_instances(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs)
    progs = {n: (nid, c) for n, nid, c in client.run("browse", "ns=2;s=/PLC/Programs")}
    assert progs["ctl"] == ("ns=2;s=/PLC/Programs/ctl", "Object")
    assert progs["timer1"] == ("ns=2;s=/PLC/Programs/timer1", "Object")  # no program given
    ctl = {n: nid for n, nid, _c in client.run("browse", "ns=2;s=/PLC/Programs/ctl")}
    assert client.run("read", ctl["Class"])[0] == "opcua_test_program:PinEcho"
    assert client.run("read", ctl["Task"])[0] == "main"
    pid = {n: (nid, c) for n, nid, c in client.run("browse", ctl["pid1"])}
    base = "ns=2;s=/PLC/Programs/ctl/pid1"
    for pin in (
        "Setpoint",
        "Input",
        "Output",
        "State",
        "ErrorBits",
        "Gain",
        "Ti",
        "Mode",
        "ModeActivate",
        "ErrorAck",
    ):
        assert pid[pin] == (f"{base}/{pin}", "Variable")
    for method in ("StartPretuning", "StartFineTuning", "SetMode", "AcknowledgeError"):
        assert pid[method] == (f"{base}/{method}", "Method")
    assert client.run("read", pid["BlockType"][0])[0] == "PIDCompact"
    assert client.run("input_arguments", f"{base}/SetMode") == [("Mode", INT32, -1)]
    timer = {n for n, _nid, _c in client.run("browse", "ns=2;s=/PLC/Programs/timer1")}
    assert "SetMode" not in timer and "PT" in timer  # a TON has no PID methods


@pytest.mark.parametrize(
    ("user", "tag", "level"),
    [
        (None, "t.real_rw", READ | HISTORY),
        ("vera", "t.bool_rw", READ),
        ("otto", "t.bool_rw", READ | WRITE),
        ("otto", "t.real_ro", READ),
        ("otto", "plc.cmd_stop", READ),
        ("erik", "plc.cmd_stop", READ | WRITE),
    ],
)
def test_user_access_level_follows_the_role(
    rs: RunningServer, client: ClientProcess, user: str | None, tag: str, level: int
) -> None:
    login(client, rs, user)
    a = client.run("attributes", f"ns=2;s={tag}")
    assert a["user_access_level"] == level
    assert a["access_level"] & level == level


@pytest.mark.parametrize(
    ("user", "method", "ok"),
    [
        (None, "/PLC/Programs/ctl/pid1/SetMode", False),
        ("vera", "/PLC/Programs/ctl/pid1/SetMode", False),
        ("otto", "/PLC/Programs/ctl/pid1/SetMode", True),
        ("otto", "/PLC/Stop", False),
        ("erik", "/PLC/Stop", True),
    ],
)
def test_user_executable_follows_the_role(
    rs: RunningServer, client: ClientProcess, user: str | None, method: str, ok: bool
) -> None:
    login(client, rs, user)
    assert client.run("user_executable", f"ns=2;s={method}") is ok


def test_nobody_may_change_the_address_space(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs, "erik")
    with pytest.raises(ClientError) as err:
        client.run("add_folder", "ns=2;s=/PLC", "intruder")
    assert err.value.status == "BadUserAccessDenied"
    assert "intruder" not in {n for n, _i, _c in client.run("browse", "ns=2;s=/PLC")}


# --- publishing ---------------------------------------------------------------------------


def test_values_carry_the_scan_time_as_source_timestamp(
    rs: RunningServer, client: ClientProcess
) -> None:
    login(client, rs)
    rs.plant.pressure = 3.25
    rs.step()
    scan_time = datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)
    value, status, src, vt = client.run("read", "ns=2;s=sensor.pressure")
    assert (value, status, vt) == (3.25, "Good", "Float")
    assert datetime.fromisoformat(src) == scan_time
    cycles, _s, _src, vt = client.run("read", "ns=2;s=plc.cycle_count")
    assert cycles == rs.engine.cycle and vt == "UInt32"


def test_subscription_receives_changes(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs)
    nodes = ["ns=2;s=sensor.pressure", "ns=2;s=/PLC/Programs/ctl/pid2/Input"]
    assert client.run("subscribe", nodes) == 2
    for p in (4.5, 5.75):
        rs.plant.pressure = p
        rs.step()
        wall = datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)
        seen = client.run("changes", nodes[1], p)
        got = [c for c in seen if c[1] == p]
        assert {c[0] for c in got} == set(nodes)  # the tag and the pin that shows it
        assert all(c[2] == "Good" and datetime.fromisoformat(c[3]) == wall for c in got)


def test_faulted_sensor_is_bad(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs)
    rs.plant.pressure = 6.0
    rs.plant.fault = True
    try:
        rs.step()
        value, status, _src, _vt = client.run("read", "ns=2;s=sensor.pressure")
        assert (value, status) == (None, "BadSensorFailure")
        assert client.run("read", "ns=2;s=t.real_rw")[1] == "Good"  # others stay good
    finally:
        rs.plant.fault = False
    rs.step()
    assert client.run("read", "ns=2;s=sensor.pressure")[:2] == (6.0, "Good")


# --- writes -------------------------------------------------------------------------------

GOOD_WRITE = [
    ("t.bool_rw", True, "Boolean"),
    ("t.int_rw", -42, "Int16"),
    ("t.dint_rw", -100_000, "Int32"),
    ("t.uint_rw", 65_535, "UInt16"),
    ("t.udint_rw", 4_000_000_000, "UInt32"),
    ("t.word_rw", 0xBEEF, "UInt16"),
    ("t.dword_rw", 0xDEADBEEF, "UInt32"),
    ("t.real_rw", 2.5, "Float"),
    ("t.lreal_rw", 11.125, "Double"),
    ("t.time_rw", 1500, "Int32"),
]


def test_operator_writes_every_type_in_one_request(
    rs: RunningServer, client: ClientProcess
) -> None:
    login(client, rs, "otto")
    items = [(f"ns=2;s={t}", v, vt) for t, v, vt in GOOD_WRITE]
    assert client.run("write", items) == ["Good"] * len(items)
    rs.step()
    snap = rs.engine.snapshot()
    for tag, value, vt in GOOD_WRITE:
        assert snap[tag] == value
        assert client.run("read", f"ns=2;s={tag}")[0] == value
        assert client.run("read", f"ns=2;s={tag}")[3] == vt


@pytest.mark.parametrize(
    ("user", "items", "codes"),
    [
        # exact DataType or BadTypeMismatch
        ("otto", [("t.real_rw", 3.0, "Double")], ["BadTypeMismatch"]),
        ("otto", [("t.int_rw", 3, "Int32")], ["BadTypeMismatch"]),
        ("otto", [("t.bool_rw", 1, "Int16")], ["BadTypeMismatch"]),
        # the tag's range, finite numbers
        ("otto", [("t.real_rw", 10.5, "Float")], ["BadOutOfRange"]),
        ("otto", [("t.int_rw", -101, "Int16")], ["BadOutOfRange"]),
        ("otto", [("t.time_rw", 60_001, "Int32")], ["BadOutOfRange"]),
        ("otto", [("t.real_rw", math.nan, "Float")], ["BadOutOfRange"]),
        # read-only tags, and nodes that are not tags
        ("otto", [("t.real_ro", 1.0, "Float")], ["BadNotWritable"]),
        ("erik", [("t.real_ro", 1.0, "Float")], ["BadNotWritable"]),
        ("otto", [("t.real_rw/EURange", 1.0, "Float")], ["BadNotWritable"]),
        # roles
        ("vera", [("t.real_rw", 3.0, "Float")], ["BadUserAccessDenied"]),
        (None, [("t.real_rw", 3.0, "Float")], ["BadUserAccessDenied"]),
        ("otto", [("plc.cmd_stop", True, "Boolean")], ["BadUserAccessDenied"]),
        # one bad item refuses the whole request
        (
            "otto",
            [
                ("t.real_rw", 7.0, "Float"),
                ("t.int_rw", 500, "Int16"),
                ("t.bool_rw", False, "Boolean"),
            ],
            ["BadRequestNotAllowed", "BadOutOfRange", "BadRequestNotAllowed"],
        ),
        (
            "otto",
            [("t.real_rw", 7.0, "Float"), ("t.real_ro", 1.0, "Float")],
            ["BadRequestNotAllowed", "BadNotWritable"],
        ),
    ],
)
def test_bad_writes_change_nothing(
    rs: RunningServer,
    client: ClientProcess,
    user: str | None,
    items: list[tuple[str, object, str]],
    codes: list[str],
) -> None:
    login(client, rs, user)
    before = dict(rs.engine.snapshot())
    assert client.run("write", [(f"ns=2;s={t}", v, vt) for t, v, vt in items]) == codes
    rs.step()
    after = rs.engine.snapshot()
    for tag, _v, _vt in items:
        if tag in before:
            assert after[tag] == before[tag]


def test_write_other_attribute_is_refused(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs, "erik")
    code = client.run("write_attribute", "ns=2;s=t.real_rw", "DisplayName", "x", "String")
    assert code == "BadNotWritable"


def test_write_through_a_pin_writes_the_tag(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs, "otto")
    pin = "ns=2;s=/PLC/Programs/ctl/pid2/Setpoint"  # pid2's Setpoint pin is t.real_rw
    assert client.run("write", [(pin, 8.5, "Float")]) == ["Good"]
    rs.step()
    assert rs.engine.snapshot()["t.real_rw"] == 8.5
    assert client.run("read", "ns=2;s=t.real_rw")[0] == 8.5


def test_engineer_writes_runtime_command_tags(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs, "erik")
    assert client.run("write", [("ns=2;s=plc.cmd_stop", True, "Boolean")]) == ["Good"]
    rs.step()
    assert client.run("read", "ns=2;s=plc.state")[0] == 0  # STOP
    assert client.run("write", [("ns=2;s=plc.cmd_run", True, "Boolean")]) == ["Good"]
    rs.step()
    assert client.run("read", "ns=2;s=plc.state")[0] == 1  # RUN


# --- methods ------------------------------------------------------------------------------

PID1 = "ns=2;s=/PLC/Programs/ctl/pid1"
PID2 = "ns=2;s=/PLC/Programs/ctl/pid2"


@pytest.mark.parametrize(
    ("method", "args", "state"),
    [
        ("SetMode", [(3, "Int32")], 3),
        ("StartPretuning", [], 1),
        ("StartFineTuning", [], 2),
        ("SetMode", [(4, "Int32")], 4),
    ],
)
def test_pid_mode_methods(
    rs: RunningServer, client: ClientProcess, method: str, args: list[tuple[int, str]], state: int
) -> None:
    login(client, rs, "otto")
    with rs.stepping():  # the call answers once the program switched State
        result = client.run("call", PID1, f"{PID1}/{method}", args)
    assert result == ("Good", ["Good"] * len(args))
    snap = rs.engine.snapshot()
    assert (snap["pid1.mode"], snap["pid1.state"], snap["pid1.mode_activate"]) == (
        state,
        state,
        False,
    )
    assert client.run("read", f"{PID1}/State")[0] == state


def test_acknowledge_error(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs, "otto")
    rs.engine.image.set("pid1.error_bits", 0x10)  # the engine is idle between steps
    rs.step()
    assert client.run("read", f"{PID1}/ErrorBits")[0] == 0x10
    assert client.run("call", PID1, f"{PID1}/AcknowledgeError", []) == ("Good", [])
    rs.step()
    assert client.run("read", f"{PID1}/ErrorBits")[0] == 0
    assert rs.engine.snapshot()["pid1.error_ack"] is False


@pytest.mark.parametrize(
    ("user", "obj", "method", "args", "result"),
    [
        (
            "otto",
            PID1,
            f"{PID1}/SetMode",
            [(9, "Int32")],
            ("BadInvalidArgument", ["BadOutOfRange"]),
        ),
        (
            "otto",
            PID1,
            f"{PID1}/SetMode",
            [(3.0, "Double")],
            ("BadInvalidArgument", ["BadTypeMismatch"]),
        ),
        ("otto", PID1, f"{PID1}/SetMode", [], ("BadArgumentsMissing", [])),
        ("otto", PID1, f"{PID1}/StartPretuning", [(1, "Int32")], ("BadTooManyArguments", ["Good"])),
        ("otto", PID2, f"{PID2}/SetMode", [(3, "Int32")], ("BadNotSupported", ["Good"])),
        ("otto", PID2, f"{PID2}/AcknowledgeError", [], ("BadNotSupported", [])),
        ("otto", PID2, f"{PID1}/SetMode", [(3, "Int32")], ("BadMethodInvalid", ["Good"])),
        ("vera", PID1, f"{PID1}/SetMode", [(3, "Int32")], ("BadUserAccessDenied", ["Good"])),
        (None, PID1, f"{PID1}/StartPretuning", [], ("BadUserAccessDenied", [])),
        ("otto", "ns=2;s=/PLC", "ns=2;s=/PLC/Stop", [], ("BadUserAccessDenied", [])),
    ],
)
def test_refused_calls_change_nothing(
    rs: RunningServer,
    client: ClientProcess,
    user: str | None,
    obj: str,
    method: str,
    args: list[tuple[object, str]],
    result: tuple[str, list[str]],
) -> None:
    login(client, rs, user)
    before = dict(rs.engine.snapshot())
    assert client.run("call", obj, method, args) == result
    rs.step()
    after = rs.engine.snapshot()
    for tag in ("pid1.mode", "pid1.state", "pid1.mode_activate", "plc.state"):
        assert after[tag] == before[tag]


def test_plc_run_stop_reset(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs, "erik")
    plc = "ns=2;s=/PLC"
    assert client.run("call", plc, f"{plc}/Stop", []) == ("Good", [])
    rs.step()
    assert rs.engine.snapshot()["plc.state"] == 0
    assert client.run("call", plc, f"{plc}/Run", []) == ("Good", [])
    rs.step()
    assert rs.engine.snapshot()["plc.state"] == 1
    assert client.run("call", plc, f"{plc}/ResetFault", []) == ("Good", [])
    rs.step()
    assert rs.engine.snapshot()["plc.state"] == 1


def test_a_write_the_engine_does_not_take_in_time_is_refused_and_never_applied(
    rs: RunningServer, client: ClientProcess
) -> None:
    login(client, rs, "erik")
    rs.step()
    before = rs.engine.snapshot()
    timeout_s = rs.cfg.write_timeout_ms / 1000
    rs.latching = False  # the engine takes no writes: as frozen, for the server
    try:
        t0 = time.monotonic()
        items = [("ns=2;s=t.real_rw", 7.5, "Float"), ("ns=2;s=t.int_rw", 9, "Int16")]
        assert client.run("write", items) == ["BadTimeout", "BadTimeout"]
        assert time.monotonic() - t0 >= timeout_s  # refused only once the bound passed
        plc = "ns=2;s=/PLC"
        assert client.run("call", plc, f"{plc}/Stop", []) == ("BadTimeout", [])
        # reads go on from the last snapshot meanwhile
        assert client.run("read", "ns=2;s=t.real_rw")[0] == before["t.real_rw"]
    finally:
        rs.latching = True
    rs.step(3)  # the engine runs again: what was refused is never applied
    after = rs.engine.snapshot()
    for tag in ("t.real_rw", "t.int_rw", "plc.state"):
        assert after[tag] == before[tag], tag
    assert client.run("write", [("ns=2;s=t.real_rw", 7.5, "Float")]) == ["Good"]
    assert rs.engine.snapshot()["t.real_rw"] == 7.5  # Good means the snapshot shows it


# --- history ------------------------------------------------------------------------------


def test_history_read_returns_the_trend(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs, "vera")
    start = datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)
    expected = []
    for p in (1.0, 1.5, 2.25, 3.0):
        rs.plant.pressure = p
        rs.step()
        expected.append((p, datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)))
    end = expected[-1][1]
    for node in ("ns=2;s=sensor.pressure", f"{PID2}/Input"):  # the pin reads the tag's history
        rows = client.run("history", node, start.isoformat(), end.isoformat(), 0)
        got = [(v, datetime.fromisoformat(ts)) for v, status, ts in rows if status == "Good"]
        assert got[-4:] == expected
    with pytest.raises(ClientError) as err:  # no history: the client is told so (Part 11)
        client.run("history", "ns=2;s=t.bool_rw", start.isoformat(), end.isoformat(), 0)
    assert err.value.status == "BadHistoryOperationUnsupported"


# --- logins -------------------------------------------------------------------------------


def test_wrong_password_and_permissive_admin_are_refused(
    rs: RunningServer, client: ClientProcess
) -> None:
    for user, password in (("otto", "wrong-password"), ("admin", "anything"), ("Admin", "")):
        with pytest.raises(ClientError) as err:
            client.run("connect", rs.url, user, password)
        assert err.value.status == "BadUserAccessDenied"


def test_endpoint_offers_none_with_anonymous_and_username(
    rs: RunningServer, client: ClientProcess, tmp_path: Path
) -> None:
    eps = client.run("endpoints", rs.url)
    assert eps == [("None", "None_", ["Anonymous", "UserName"])]


def test_server_clock_keeps_going(rs: RunningServer, client: ClientProcess) -> None:
    login(client, rs)
    current, status, _src, _vt = client.run("read", "i=2258")  # ServerStatus.CurrentTime
    assert status == "Good"
    assert abs((datetime.now(UTC) - current).total_seconds()) < 1.8  # ticked once a second

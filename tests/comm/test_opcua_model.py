"""The planned information model (pure: no server, no network)."""

from __future__ import annotations

import pytest
from asyncua import ua

from plc_runtime.comm.opcua.model import ModelError, is_analog, plan_model
from plc_runtime.comm.opcua.units import CEFACT_URI, eu_information, unece_code, unit_id
from plc_runtime.image.tagspec import TagSpec
from plc_runtime.project.loader import PlcConfig, loads
from plc_runtime.scan.engine import ScanEngine
from tests.comm.opcua_support import PROJECT

BASE = """
tasks: [{name: main, interval_ms: 10}]
tags:
  - {name: a.x, type: REAL, unit: bar, range: [0, 5], description: x of a}
  - {name: a.b.y, type: BOOL, access: readwrite}
  - {name: z, type: INT}
"""


def plan(text: str) -> tuple[PlcConfig, object]:
    cfg = loads(text)
    return cfg, plan_model(cfg, 2, ScanEngine(cfg, retain=False).snapshot(), 10.0)


def ids(p: object) -> dict[str, list[str]]:
    return {t: [n.to_string() for n in nodes] for t, nodes in p.tag_nodes.items()}  # type: ignore[attr-defined]


def test_tag_node_ids_are_the_tag_names() -> None:
    _cfg, p = plan(BASE)
    got = ids(p)
    assert got["a.x"] == ["ns=2;s=a.x"]
    assert got["a.b.y"] == ["ns=2;s=a.b.y"]
    assert got["plc.state"] == ["ns=2;s=plc.state"]


def test_node_ids_survive_edits_that_do_not_touch_the_tag() -> None:
    _c, before = plan(BASE)
    edited = BASE.replace(
        "  - {name: z, type: INT}",
        "  - {name: new.tag, type: DWORD}\n  - {name: z, type: INT, opcua: {path: Moved/Here/z}}",
    ).replace("x of a", '"x of a, described anew"')
    _c, after = plan(edited)
    b, a = ids(before), ids(after)
    for tag in b:
        assert a[tag] == b[tag]  # moved, re-described or untouched: same NodeId
    assert a["new.tag"] == ["ns=2;s=new.tag"]


def test_folders_follow_the_paths() -> None:
    _c, p = plan(BASE)
    items = {i.RequestedNewNodeId.to_string(): i for i in p.items}  # type: ignore[attr-defined]
    assert items["ns=2;s=a.b.y"].ParentNodeId.to_string() == "ns=2;s=/PLC/a/b"
    assert items["ns=2;s=/PLC/a/b"].ParentNodeId.to_string() == "ns=2;s=/PLC/a"
    assert items["ns=2;s=/PLC/a"].ParentNodeId.to_string() == "ns=2;s=/PLC"
    assert items["ns=2;s=z"].ParentNodeId.to_string() == "ns=2;s=/PLC"
    assert items["ns=2;s=/PLC"].ParentNodeId == ua.NodeId(85)  # the Objects folder
    # parents come before their children, so one AddNodes call builds the tree
    order = list(items)
    for nid, item in items.items():
        parent = item.ParentNodeId.to_string()
        if parent in items:
            assert order.index(parent) < order.index(nid)


@pytest.mark.parametrize(
    ("path", "clash"),
    [("Programs/x", "Programs"), ("Run", "Run"), ("a", "a")],
)
def test_names_that_would_clash_are_refused(path: str, clash: str) -> None:
    text = BASE + f"  - {{name: q, type: INT, opcua: {{path: {path}}}}}\n"
    with pytest.raises(ModelError, match=f"'{clash}'"):
        plan(text)


def test_instances_need_no_pid_methods_unless_pid() -> None:
    cfg = loads(PROJECT.read_text(), base_dir=PROJECT.parent)
    p = plan_model(cfg, 3, ScanEngine(cfg, retain=False).snapshot(), 10.0)
    names = {b.nodeid.Identifier: b.name for b in p.methods.values()}
    assert names["/PLC/Programs/ctl/pid1/SetMode"] == "SetMode"
    assert names["/PLC/Run"] == "Run"
    assert not any(i.startswith("/PLC/Programs/timer1/") for i in names)
    assert all(n.NamespaceIndex == 3 for n in p.methods)


def spec(typ: str, **kw: object) -> TagSpec:
    from plc_runtime.image.iectypes import IecType

    return TagSpec(name="t", type=IecType(typ), **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("tag", "analog"),
    [
        (spec("REAL", unit="bar"), True),
        (spec("REAL"), False),
        (spec("INT", lo=0.0, hi=10.0), True),
        (spec("TIME"), True),
        (spec("BOOL"), False),
        (spec("WORD", unit="%"), False),  # bit strings are not analog
        (spec("DWORD"), False),
    ],
)
def test_which_tags_are_analog(tag: TagSpec, analog: bool) -> None:
    assert is_analog(tag) is analog


@pytest.mark.parametrize(
    ("unit", "code"),
    [
        ("L/min", "L2"),
        ("l/min", "L2"),
        ("bar", "BAR"),
        ("%", "P1"),
        ("km/h", "KMH"),
        ("ms", "C26"),
        ("°C", "CEL"),
        ("m3/h", "MQH"),
        ("rpm", "RPM"),
    ],
)
def test_unece_codes(unit: str, code: str) -> None:
    assert unece_code(unit) == code
    # Part 8: each character is one byte of the Int32, the first one highest
    assert unit_id(code) == int.from_bytes(code.encode("ascii"), "big")
    eu = eu_information(unit)
    assert (eu.NamespaceUri, eu.UnitId) == (CEFACT_URI, int.from_bytes(code.encode(), "big"))


def test_unit_without_code() -> None:
    eu = eu_information("L/ha")
    assert (eu.UnitId, eu.DisplayName.Text) == (-1, "L/ha")
    assert unece_code("L/ha") is None

"""The Sparkplug B session state without a broker; payloads decoded by pysparkplug (an
independent implementation with its own generated protobuf module)."""

from __future__ import annotations

import struct

import pysparkplug as psp
import pytest
from pysparkplug import _protobuf as pspb

from plc_runtime.comm.mqtt.proto import DataType
from plc_runtime.comm.mqtt.session import CommandError, Session
from plc_runtime.image.iectypes import IecType
from plc_runtime.image.tagspec import TagSpec

TAGS = [
    TagSpec("spray.flow", IecType.REAL, unit="L/min", lo=0.0, hi=120.0),
    TagSpec("spray.flow_sp", IecType.REAL, unit="L/min", lo=0.0, hi=100.0, access="readwrite"),
    TagSpec("pump.on", IecType.BOOL, access="readwrite"),
    TagSpec("count", IecType.INT),
    TagSpec("total", IecType.LREAL),
]
VALUES = {"spray.flow": 12.5, "spray.flow_sp": 40.0, "pump.on": False, "count": -7, "total": 1.25}


def session(**kw: object) -> Session:
    return Session(TAGS, group_id="farm", edge_node_id="robot1", device_id="plc",
                   deadband={"spray.flow": 0.5}, **kw)  # type: ignore[arg-type]


def test_topics() -> None:
    s = session()
    assert s.topic("NBIRTH") == "spBv1.0/farm/NBIRTH/robot1"
    assert s.topic("DDATA") == "spBv1.0/farm/DDATA/robot1/plc"
    assert s.topic("DCMD") == "spBv1.0/farm/DCMD/robot1/plc"


def test_births_carry_every_tag_with_alias_datatype_unit_range() -> None:
    s = session(bd_seq=3)
    (nt, nraw), (dt, draw) = s.births(VALUES, 1_700_000_000_123)
    assert nt.endswith("/NBIRTH/robot1") and dt.endswith("/DBIRTH/robot1/plc")
    nb = psp.NBirth.decode(nraw)
    assert nb.seq == 0 and nb.timestamp == 1_700_000_000_123
    by = {m.name: m for m in nb.metrics}
    assert by["bdSeq"].value == 3
    assert by["Node Control/Rebirth"].value is False
    assert by["Node Control/Rebirth"].datatype == psp.DataType.BOOLEAN
    db = psp.DBirth.decode(draw)
    assert db.seq == 1
    got = {m.name: (m.alias, m.datatype, m.value) for m in db.metrics}
    assert got == {
        "spray.flow": (1, psp.DataType.FLOAT, 12.5),
        "spray.flow_sp": (2, psp.DataType.FLOAT, 40.0),
        "pump.on": (3, psp.DataType.BOOLEAN, False),
        "count": (4, psp.DataType.INT16, -7),
        "total": (5, psp.DataType.DOUBLE, 1.25),
    }
    # properties, read with pysparkplug's own protobuf classes
    pb = pspb.Payload.FromString(draw)
    flow = pb.metrics[0]
    props = dict(zip(flow.properties.keys, flow.properties.values, strict=True))
    assert props["engUnit"].string_value == "L/min"
    assert props["engUnit"].type == DataType.String == 12
    assert (props["engLow"].double_value, props["engHigh"].double_value) == (0.0, 120.0)
    assert props["readOnly"].boolean_value is True
    sp = dict(zip(pb.metrics[1].properties.keys, pb.metrics[1].properties.values, strict=True))
    assert sp["readOnly"].boolean_value is False


def test_negative_int_is_twos_complement_on_the_wire() -> None:
    s = session()
    _n, (_t, draw) = s.births(VALUES, 1)
    pb = pspb.Payload.FromString(draw)
    assert pb.metrics[3].int_value == struct.unpack("<H", struct.pack("<h", -7))[0]


def test_dcmd_negative_int_in_either_width() -> None:
    s = session()
    for raw in (struct.unpack("<H", struct.pack("<h", -3))[0],
                struct.unpack("<I", struct.pack("<i", -3))[0]):
        m = psp.Metric(timestamp=1, name="count", datatype=psp.DataType.UINT32, value=raw)
        cmd = psp.DCmd(timestamp=1, metrics=(m,)).encode(include_dtypes=True)
        assert s.dcmd_writes(cmd) == [("count", -3)]


def test_ddata_report_by_exception_with_deadband_and_aliases() -> None:
    s = session()
    _n, d = s.births(VALUES, 1)
    birth = psp.DBirth.decode(d[1])
    assert s.ddata(VALUES, 2) is None  # nothing moved
    assert s.ddata({**VALUES, "spray.flow": 12.9}, 3) is None  # 0.4 <= deadband 0.5
    topic, raw = s.ddata({**VALUES, "spray.flow": 13.1, "count": -8}, 4)  # type: ignore[misc]
    assert topic == "spBv1.0/farm/DDATA/robot1/plc"
    pb = pspb.Payload.FromString(raw)
    assert [m.name for m in pb.metrics] == ["", ""]  # aliases only
    assert [m.alias for m in pb.metrics] == [1, 4]
    dd = psp.DData.decode(raw, birth=birth)
    assert dd.seq == 2
    assert {m.name: m.value for m in dd.metrics} == {"spray.flow": pytest.approx(13.1), "count": -8}
    # the reference moved to 13.1: 13.5 is within the deadband of it, 13.7 is not
    assert s.ddata({**VALUES, "spray.flow": 13.5, "count": -8}, 5) is None
    # a tag without deadband: any change
    _t, raw = s.ddata({**VALUES, "spray.flow": 13.1, "count": -8, "total": 1.2500001}, 6)  # type: ignore[misc]
    assert [m.alias for m in pspb.Payload.FromString(raw).metrics] == [5]
    assert psp.DData.decode(raw, birth=birth).seq == 3


def test_seq_wraps_after_255_and_rebirth_restarts_at_zero() -> None:
    s = session()
    s.births(VALUES, 0)
    seqs = []
    for i in range(300):
        _t, raw = s.ddata({**VALUES, "count": i % 2}, i)  # type: ignore[misc]
        seqs.append(pspb.Payload.FromString(raw).seq)
    expected = [(2 + i) % 256 for i in range(300)]
    assert seqs == expected and 0 in seqs and max(seqs) == 255
    (_n, nraw), (_d, draw) = s.births(VALUES, 1)
    assert pspb.Payload.FromString(nraw).seq == 0 and pspb.Payload.FromString(draw).seq == 1


def test_bdseq_steps_per_connection_and_wraps() -> None:
    s = session(bd_seq=254)
    assert psp.NDeath.decode(s.ndeath()).bd_seq_metric.value == 254
    s.new_connection()
    assert s.bd_seq == 255
    s.new_connection()
    assert s.bd_seq == 0
    death = psp.NDeath.decode(s.ndeath())
    assert death.bd_seq_metric.name == "bdSeq" and death.bd_seq_metric.value == 0
    (_t, nraw), _d = s.births(VALUES, 1)
    assert {m.name: m.value for m in psp.NBirth.decode(nraw).metrics}["bdSeq"] == 0
    assert not pspb.Payload.FromString(s.ndeath()).HasField("seq")


def test_ddata_before_birth_is_refused() -> None:
    with pytest.raises(RuntimeError):
        session().ddata(VALUES, 1)


def ncmd(name: str | None, value: bool, alias: int | None = None) -> bytes:
    m = psp.Metric(timestamp=1, name=name, datatype=psp.DataType.BOOLEAN, value=value, alias=alias)
    return psp.NCmd(timestamp=1, metrics=(m,)).encode(include_dtypes=True)


def test_ncmd_rebirth() -> None:
    s = session()
    assert s.ncmd_rebirth(ncmd("Node Control/Rebirth", True))
    assert not s.ncmd_rebirth(ncmd("Node Control/Rebirth", False))
    assert not s.ncmd_rebirth(ncmd("Node Control/Reboot", True))
    assert s.ncmd_rebirth(ncmd(None, True, alias=0))
    with pytest.raises(CommandError):
        s.ncmd_rebirth(b"\xff\xff\xff")


def test_dcmd_writes_by_name_and_alias() -> None:
    s = session()
    metrics = (
        psp.Metric(timestamp=1, name="spray.flow_sp", datatype=psp.DataType.FLOAT, value=55.5),
        psp.Metric(timestamp=1, name=None, alias=4, datatype=psp.DataType.INT16, value=-3),
    )
    raw = psp.DCmd(timestamp=1, metrics=metrics).encode(include_dtypes=True)
    assert s.dcmd_writes(raw) == [("spray.flow_sp", 55.5), ("count", -3)]


@pytest.mark.parametrize(
    "raw",
    [
        b"\x12\x05garbage",
        psp.DCmd(timestamp=1, metrics=(psp.Metric(1, "nope", psp.DataType.FLOAT, 1.0),)).encode(
            include_dtypes=True),
        psp.DCmd(timestamp=1, metrics=(psp.Metric(1, "count", psp.DataType.STRING, "x"),)).encode(
            include_dtypes=True),
        psp.DCmd(timestamp=1, metrics=()).encode(include_dtypes=True),
    ],
    ids=["malformed", "unknown", "string", "empty"],
)
def test_dcmd_refused(raw: bytes) -> None:
    with pytest.raises(CommandError):
        session().dcmd_writes(raw)

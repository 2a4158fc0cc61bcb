"""The Sparkplug B payload schema, built as a protobuf descriptor in code.

Sparkplug B 3.0 defines its payload as protobuf (proto2) messages in package
``org.eclipse.tahu.protobuf``. Here the part of it an edge node of this runtime sends and
reads is declared field by field (names, numbers, labels and types as the specification's
message definitions give them) and handed to the maintained ``protobuf`` runtime, which
makes the message classes. Why a descriptor in code and not a ``.proto`` file: there is no
``protoc`` on the build path (nothing to generate at build time, no generated module to
keep in step with a file, nothing copied); the wire format is the same.

Declared: ``Payload`` (timestamp, metrics, seq, uuid, body), ``Payload.Metric`` (name,
alias, timestamp, datatype, is_historical, is_transient, is_null, properties and the scalar
value fields), ``Payload.PropertyValue``, ``Payload.PropertySet`` and
``Payload.PropertySetList``. Left out (the runtime sends none; a decoder keeps them as
unknown fields): DataSet, Template, MetaData and the extension values.
"""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

__all__ = ["PACKAGE", "DataType", "Payload"]

PACKAGE = "org.eclipse.tahu.protobuf"

_F = descriptor_pb2.FieldDescriptorProto
_OPT = _F.LABEL_OPTIONAL
_REP = _F.LABEL_REPEATED


class DataType:
    """Sparkplug B 3.0 data type numbers (the ``datatype`` of a metric or property)."""

    Int8 = 1
    Int16 = 2
    Int32 = 3
    Int64 = 4
    UInt8 = 5
    UInt16 = 6
    UInt32 = 7
    UInt64 = 8
    Float = 9
    Double = 10
    Boolean = 11
    String = 12
    DateTime = 13
    Text = 14
    PropertySet = 20
    PropertySetList = 21


def _field(
    msg: descriptor_pb2.DescriptorProto,
    name: str,
    number: int,
    ftype: int,
    *,
    label: int = _OPT,
    type_name: str = "",
    oneof: int | None = None,
) -> None:
    f = msg.field.add(name=name, number=number, type=ftype, label=label)
    if type_name:
        f.type_name = f".{PACKAGE}.Payload.{type_name}"
    if oneof is not None:
        f.oneof_index = oneof


def _scalar_values(msg: descriptor_pb2.DescriptorProto, first: int, oneof: int) -> None:
    """int, long, float, double, boolean and string value fields from number ``first`` on."""
    for i, (name, ftype) in enumerate(
        [
            ("int_value", _F.TYPE_UINT32),
            ("long_value", _F.TYPE_UINT64),
            ("float_value", _F.TYPE_FLOAT),
            ("double_value", _F.TYPE_DOUBLE),
            ("boolean_value", _F.TYPE_BOOL),
            ("string_value", _F.TYPE_STRING),
        ]
    ):
        _field(msg, name, first + i, ftype, oneof=oneof)


def _file() -> descriptor_pb2.FileDescriptorProto:
    fd = descriptor_pb2.FileDescriptorProto(
        name="plc_runtime/sparkplug_b.proto", package=PACKAGE, syntax="proto2"
    )
    payload = fd.message_type.add(name="Payload")

    pv = payload.nested_type.add(name="PropertyValue")
    _field(pv, "type", 1, _F.TYPE_UINT32)
    _field(pv, "is_null", 2, _F.TYPE_BOOL)
    pv.oneof_decl.add(name="value")
    _scalar_values(pv, 3, 0)  # 3..8
    _field(pv, "propertyset_value", 9, _F.TYPE_MESSAGE, type_name="PropertySet", oneof=0)
    _field(pv, "propertysets_value", 10, _F.TYPE_MESSAGE, type_name="PropertySetList", oneof=0)

    ps = payload.nested_type.add(name="PropertySet")
    _field(ps, "keys", 1, _F.TYPE_STRING, label=_REP)
    _field(ps, "values", 2, _F.TYPE_MESSAGE, label=_REP, type_name="PropertyValue")

    psl = payload.nested_type.add(name="PropertySetList")
    _field(psl, "propertyset", 1, _F.TYPE_MESSAGE, label=_REP, type_name="PropertySet")

    m = payload.nested_type.add(name="Metric")
    _field(m, "name", 1, _F.TYPE_STRING)
    _field(m, "alias", 2, _F.TYPE_UINT64)
    _field(m, "timestamp", 3, _F.TYPE_UINT64)
    _field(m, "datatype", 4, _F.TYPE_UINT32)
    _field(m, "is_historical", 5, _F.TYPE_BOOL)
    _field(m, "is_transient", 6, _F.TYPE_BOOL)
    _field(m, "is_null", 7, _F.TYPE_BOOL)
    _field(m, "properties", 9, _F.TYPE_MESSAGE, type_name="PropertySet")
    m.oneof_decl.add(name="value")
    _scalar_values(m, 10, 0)  # 10..15
    _field(m, "bytes_value", 16, _F.TYPE_BYTES, oneof=0)

    _field(payload, "timestamp", 1, _F.TYPE_UINT64)
    _field(payload, "metrics", 2, _F.TYPE_MESSAGE, label=_REP, type_name="Metric")
    _field(payload, "seq", 3, _F.TYPE_UINT64)
    _field(payload, "uuid", 4, _F.TYPE_STRING)
    _field(payload, "body", 5, _F.TYPE_BYTES)
    return fd


_pool = descriptor_pool.DescriptorPool()
_pool.Add(_file())
Payload: Any = message_factory.GetMessageClass(
    _pool.FindMessageTypeByName(f"{PACKAGE}.Payload")
)

"""The OPC UA information model of a project: which nodes exist, and their attributes.

``plan_model`` turns the config into an ordered list of ``AddNodesItem`` (parents before
children) plus the bindings the server needs (tag -> nodes, node -> tag, method -> action).
It is pure; ``add_model`` puts the plan into a running asyncua address space in one call.

Node ids (string identifiers in the project's namespace):

* a tag: ``ns=N;s=<tag name>``, e.g. ``ns=2;s=spray.flow_sp``; its properties
  ``<tag name>/EURange`` and ``<tag name>/EngineeringUnits``. They do not depend on the
  tag's browse path, so moving a tag to another folder keeps its NodeId;
* everything else: ``ns=N;s=/<browse path from Objects>``, e.g. ``/PLC``, ``/PLC/spray``,
  ``/PLC/Run``, ``/PLC/Programs/flow/flow_pid``, ``/PLC/Programs/flow/flow_pid/Setpoint``.
  Tag names cannot contain '/', so the two kinds never collide.

Tree: ``Objects/PLC`` (methods Run, Stop, ResetFault) holds the tag folders (from each tag's
``opcua.path``, default its dotted name) and ``Programs``, with an object per program and,
below its program, an object per function-block instance whose variables are the tags of
its pins (browse name = pin name) and, for PID types, the methods StartPretuning,
StartFineTuning, SetMode(Int32 Mode) and AcknowledgeError.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from asyncua import ua

from ...image.iectypes import TYPE_INFO, IecType
from ...image.tags import Snapshot
from ...image.tagspec import TagSpec
from ...project.loader import InstanceSpec, PlcConfig
from ...project.schema import PID_BLOCK_TYPES
from .units import eu_information

__all__ = [
    "IEC_VARIANT",
    "PID_METHODS",
    "PLC_METHODS",
    "MethodBinding",
    "ModelError",
    "ModelPlan",
    "add_model",
    "is_analog",
    "is_pid",
    "plan_model",
]

# the OPC UA built-in type of each IEC type (S7-1500 maps TIME to Int32 milliseconds too)
IEC_VARIANT: dict[IecType, ua.VariantType] = {
    IecType.BOOL: ua.VariantType.Boolean,
    IecType.INT: ua.VariantType.Int16,
    IecType.DINT: ua.VariantType.Int32,
    IecType.UINT: ua.VariantType.UInt16,
    IecType.UDINT: ua.VariantType.UInt32,
    IecType.WORD: ua.VariantType.UInt16,
    IecType.DWORD: ua.VariantType.UInt32,
    IecType.REAL: ua.VariantType.Float,
    IecType.LREAL: ua.VariantType.Double,
    IecType.TIME: ua.VariantType.Int32,
}

PLC_METHODS = ("Run", "Stop", "ResetFault")
PID_METHODS = ("StartPretuning", "StartFineTuning", "SetMode", "AcknowledgeError")
PLC_ID = "/PLC"
PROGRAMS = "Programs"
_RESERVED = {*PLC_METHODS, PROGRAMS}

_ORGANIZES = ua.NodeId(ua.ObjectIds.Organizes)
_HAS_COMPONENT = ua.NodeId(ua.ObjectIds.HasComponent)
_HAS_PROPERTY = ua.NodeId(ua.ObjectIds.HasProperty)


class ModelError(ValueError):
    """The project cannot be shown as an OPC UA tree; the message says what to rename."""


@dataclass(frozen=True)
class MethodBinding:
    """What a method node does: ``name`` on the PLC (instance None) or on an FB instance."""

    nodeid: ua.NodeId
    object_id: ua.NodeId
    name: str
    instance: InstanceSpec | None = None


@dataclass
class ModelPlan:
    ns: int
    items: list[ua.AddNodesItem] = field(default_factory=list)
    tag_nodes: dict[str, list[ua.NodeId]] = field(default_factory=dict)  # primary node first
    node_tags: dict[ua.NodeId, TagSpec] = field(default_factory=dict)  # every tag variable
    methods: dict[ua.NodeId, MethodBinding] = field(default_factory=dict)
    plc_id: ua.NodeId = field(default_factory=ua.NodeId)


def is_analog(spec: TagSpec) -> bool:
    """Numeric tags with a unit or a range (and every TIME) are AnalogItemType."""
    if spec.type in (IecType.BOOL, IecType.WORD, IecType.DWORD):
        return False
    return bool(spec.unit) or spec.lo is not None or spec.type is IecType.TIME


def is_pid(inst: InstanceSpec) -> bool:
    """A PID_Compact instance (type PIDCompact or PID_Compact): it gets the methods
    StartPretuning, StartFineTuning, SetMode and AcknowledgeError, which answer
    BadNotSupported where a pin they write is not wired. Other blocks (FuzzyPID) get none;
    the loader refuses a type that is no block (``project.schema.BLOCK_TYPES``)."""
    return inst.type in PID_BLOCK_TYPES


def access_level(spec: TagSpec) -> int:
    level = ua.AccessLevel.CurrentRead.mask
    if spec.writable:
        level |= ua.AccessLevel.CurrentWrite.mask
    if spec.history:
        level |= ua.AccessLevel.HistoryRead.mask
    return level


class _Planner:
    def __init__(self, ns: int, sampling_ms: float) -> None:
        self.plan = ModelPlan(ns)
        self.ns = ns
        self.sampling_ms = sampling_ms
        self.names: dict[ua.NodeId, dict[str, str]] = {}  # parent -> browse name -> what

    def nid(self, ident: str) -> ua.NodeId:
        return ua.NodeId(ident, self.ns)

    def _claim(self, parent: ua.NodeId, name: str, what: str) -> None:
        taken = self.names.setdefault(parent, {})
        if name in taken and taken[name] != what:
            raise ModelError(
                f"OPC UA: {what} and {taken[name]} would both be '{name}' under "
                f"{parent.Identifier}; give one of them another opcua.path or name"
            )
        taken[name] = what

    def add(
        self,
        nodeid: ua.NodeId,
        parent: ua.NodeId,
        name: str,
        cls: ua.NodeClass,
        ref: ua.NodeId,
        typedef: int | None,
        attrs: object,
        *,
        std_name: bool = False,
        what: str = "",
    ) -> None:
        self._claim(parent, name, what or f"'{nodeid.Identifier}'")
        item = ua.AddNodesItem()
        item.RequestedNewNodeId = nodeid
        item.BrowseName = ua.QualifiedName(name, 0 if std_name else self.ns)
        item.NodeClass = cls
        item.ParentNodeId = parent
        item.ReferenceTypeId = ref
        if typedef is not None:
            item.TypeDefinition = ua.NodeId(typedef)
        item.NodeAttributes = attrs
        self.plan.items.append(item)

    def obj(
        self,
        nodeid: ua.NodeId,
        parent: ua.NodeId,
        name: str,
        desc: str,
        ref: ua.NodeId,
        typedef: int = ua.ObjectIds.BaseObjectType,
    ) -> None:
        attrs = ua.ObjectAttributes()
        attrs.DisplayName = ua.LocalizedText(name)
        attrs.Description = ua.LocalizedText(desc)
        self.add(nodeid, parent, name, ua.NodeClass.Object, ref, typedef, attrs)

    def prop(
        self,
        parent: ua.NodeId,
        name: str,
        value: ua.Variant,
        datatype: int,
        *,
        std: bool = True,
        value_rank: int = -1,
    ) -> None:
        attrs = ua.VariableAttributes()
        attrs.DisplayName = ua.LocalizedText(name)
        attrs.Value = value
        attrs.DataType = ua.NodeId(datatype)
        attrs.ValueRank = value_rank
        if value_rank >= 0:
            attrs.ArrayDimensions = [0]
        nodeid = self.nid(f"{parent.Identifier}/{name}")
        self.add(
            nodeid,
            parent,
            name,
            ua.NodeClass.Variable,
            _HAS_PROPERTY,
            ua.ObjectIds.PropertyType,
            attrs,
            std_name=std,
        )

    def variable(
        self,
        nodeid: ua.NodeId,
        parent: ua.NodeId,
        name: str,
        spec: TagSpec,
        value: bool | int | float,
        ref: ua.NodeId,
        description: str,
    ) -> None:
        analog = is_analog(spec)
        vt = IEC_VARIANT[spec.type]
        attrs = ua.VariableAttributes()
        attrs.DisplayName = ua.LocalizedText(name)
        attrs.Description = ua.LocalizedText(description)
        attrs.Value = ua.Variant(value, vt)
        attrs.DataType = ua.NodeId(vt.value)
        attrs.ValueRank = ua.ValueRank.Scalar
        attrs.AccessLevel = attrs.UserAccessLevel = access_level(spec)
        attrs.MinimumSamplingInterval = self.sampling_ms
        attrs.Historizing = spec.history
        typedef = ua.ObjectIds.AnalogItemType if analog else ua.ObjectIds.BaseDataVariableType
        self.add(
            nodeid,
            parent,
            name,
            ua.NodeClass.Variable,
            ref,
            typedef,
            attrs,
            what=f"tag '{spec.name}'",
        )
        self.plan.node_tags[nodeid] = spec
        self.plan.tag_nodes.setdefault(spec.name, []).append(nodeid)
        if analog:
            info = TYPE_INFO[spec.type]
            lo = info.lo if spec.lo is None else spec.lo
            hi = info.hi if spec.hi is None else spec.hi
            rng = ua.Range(Low=float(lo), High=float(hi))
            self.prop(
                nodeid,
                "EURange",
                ua.Variant(rng, ua.VariantType.ExtensionObject),
                ua.ObjectIds.Range,
            )
            if spec.unit or spec.type is IecType.TIME:
                eu = eu_information(spec.unit or "ms")
                self.prop(
                    nodeid,
                    "EngineeringUnits",
                    ua.Variant(eu, ua.VariantType.ExtensionObject),
                    ua.ObjectIds.EUInformation,
                )

    def method(
        self,
        nodeid: ua.NodeId,
        parent: ua.NodeId,
        name: str,
        desc: str,
        binding: MethodBinding,
        inputs: Iterable[ua.Argument] = (),
    ) -> None:
        attrs = ua.MethodAttributes()
        attrs.DisplayName = ua.LocalizedText(name)
        attrs.Description = ua.LocalizedText(desc)
        attrs.Executable = attrs.UserExecutable = True
        self.add(nodeid, parent, name, ua.NodeClass.Method, _HAS_COMPONENT, None, attrs)
        args = list(inputs)
        if args:
            self.prop(
                nodeid,
                "InputArguments",
                ua.Variant(args, ua.VariantType.ExtensionObject),
                ua.ObjectIds.Argument,
                value_rank=1,
            )
        self.plan.methods[nodeid] = binding


_PID_DESC = {
    "StartPretuning": "Mode 1 (pretuning) + ModeActivate",
    "StartFineTuning": "Mode 2 (fine tuning) + ModeActivate",
    "SetMode": "Mode := Mode argument + ModeActivate (0 inactive, 3 automatic, 4 manual, ...)",
    "AcknowledgeError": "ErrorAck := TRUE",
}
_PLC_DESC = {
    "Run": "go to RUN (faulted tasks are reset)",
    "Stop": "go to STOP (outputs to their safe values)",
    "ResetFault": "reset faulted tasks to RUN",
}


def plan_model(config: PlcConfig, ns: int, snapshot: Snapshot, sampling_ms: float) -> ModelPlan:
    """The nodes of ``config`` in namespace ``ns``, with values from ``snapshot``."""
    p = _Planner(ns, sampling_ms)
    plan = p.plan
    objects = ua.NodeId(ua.ObjectIds.ObjectsFolder)
    plc = plan.plc_id = p.nid(PLC_ID)
    p.obj(plc, objects, "PLC", config.project.description or config.project.name, _ORGANIZES)
    for name in PLC_METHODS:
        p.method(
            p.nid(f"{PLC_ID}/{name}"),
            plc,
            name,
            _PLC_DESC[name],
            MethodBinding(p.nid(f"{PLC_ID}/{name}"), plc, name),
        )

    folders: dict[str, ua.NodeId] = {}
    for spec in config.tags:
        *dirs, leaf = spec.opcua_path.split("/")
        parent = plc
        for depth in range(len(dirs)):
            path = "/".join(dirs[: depth + 1])
            if path not in folders:
                if depth == 0 and dirs[0] in _RESERVED:
                    raise ModelError(
                        f"OPC UA: tag '{spec.name}' is placed in '{dirs[0]}', a name the PLC "
                        "object uses itself; give the tag another opcua.path"
                    )
                folders[path] = p.nid(f"{PLC_ID}/{path}")
                p.obj(folders[path], parent, dirs[depth], "", _ORGANIZES, ua.ObjectIds.FolderType)
            parent = folders[path]
        if parent == plc and leaf in _RESERVED:
            raise ModelError(
                f"OPC UA: tag '{spec.name}' would be named '{leaf}' next to the PLC's own "
                f"'{leaf}'; give it another opcua.path"
            )
        p.variable(
            p.nid(spec.name), parent, leaf, spec, snapshot[spec.name], _ORGANIZES, spec.description
        )

    progs = p.nid(f"{PLC_ID}/{PROGRAMS}")
    p.obj(
        progs,
        plc,
        PROGRAMS,
        "the programs and their function-block instances",
        _ORGANIZES,
        ua.ObjectIds.FolderType,
    )
    prog_ids: dict[str, ua.NodeId] = {}
    tasks = {pn: t.name for t in config.tasks for pn in t.programs}
    for prog in config.programs:
        pid = prog_ids[prog.name] = p.nid(f"{PLC_ID}/{PROGRAMS}/{prog.name}")
        p.obj(pid, progs, prog.name, f"program {prog.ref}", _ORGANIZES)
        p.prop(
            pid,
            "Class",
            ua.Variant(prog.ref, ua.VariantType.String),
            ua.ObjectIds.String,
            std=False,
        )
        p.prop(
            pid,
            "Task",
            ua.Variant(tasks.get(prog.name, ""), ua.VariantType.String),
            ua.ObjectIds.String,
            std=False,
        )
    for inst in config.instances:
        _plan_instance(p, config, inst, prog_ids.get(inst.program, progs), snapshot)
    return plan


def _plan_instance(
    p: _Planner, config: PlcConfig, inst: InstanceSpec, parent: ua.NodeId, snapshot: Snapshot
) -> None:
    oid = p.nid(f"{parent.Identifier}/{inst.name}")
    ref = _HAS_COMPONENT if parent.Identifier != f"{PLC_ID}/{PROGRAMS}" else _ORGANIZES
    p.obj(oid, parent, inst.name, inst.description or inst.type, ref)
    p.prop(
        oid,
        "BlockType",
        ua.Variant(inst.type, ua.VariantType.String),
        ua.ObjectIds.String,
        std=False,
    )
    for pin, tag in inst.pins:
        spec = config.tag(tag)
        desc = f"{spec.description} (tag {tag})" if spec.description else f"tag {tag}"
        p.variable(
            p.nid(f"{oid.Identifier}/{pin}"), oid, pin, spec, snapshot[tag], _HAS_COMPONENT, desc
        )
    if not is_pid(inst):
        return
    for name in PID_METHODS:
        mid = p.nid(f"{oid.Identifier}/{name}")
        inputs = []
        if name == "SetMode":
            inputs.append(
                ua.Argument(
                    Name="Mode",
                    DataType=ua.NodeId(ua.ObjectIds.Int32),
                    ValueRank=-1,
                    Description=ua.LocalizedText("PID_Compact mode: 0..4 (see State)"),
                )
            )
        p.method(mid, oid, name, _PID_DESC[name], MethodBinding(mid, oid, name, inst), inputs)


async def add_model(session: object, plan: ModelPlan) -> None:
    """Add the planned nodes through ``session.add_nodes`` (asyncua's internal session)."""
    results = await session.add_nodes(plan.items)  # type: ignore[attr-defined]
    for item, res in zip(plan.items, results, strict=True):
        if not res.StatusCode.is_good():
            raise ModelError(
                f"OPC UA: adding node {item.RequestedNewNodeId.to_string()} failed: "
                f"{res.StatusCode.name}"
            )

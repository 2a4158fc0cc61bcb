"""Client writes and method calls, translated to the gateway's submit and command doors.

A Write request is checked as a whole before anything is applied: every item must name a tag
variable, the Value attribute, a writable tag the user may write, and a value of the tag's
exact DataType (a node that does not exist answers ``BadNodeIdUnknown``, one that is not
a tag ``BadNotWritable``); then the gateway validates the values (range, finiteness) as
one request.
If any item fails, nothing is queued: the failing items answer their own status code and the
others ``BadRequestNotAllowed`` ("the request as a whole was refused"). Accepted values go
through the write door (``comm.ack``): the engine applies them at the next input latch,
and the Write answers Good only once the snapshot that shows them is published. If the
engine does not take them within ``comm.write_timeout_ms``, every item answers
``BadTimeout`` and nothing is applied, then or later; an engine that is not running
answers ``BadResourceUnavailable``, as does a server with too many writes waiting.

Method calls on function-block instances become writes of the instance's pin tags through
the same door and are acknowledged the same way (e.g. SetMode(3) -> {Mode: 3, ModeActivate:
TRUE}); the owning program passes them to the block and resets ModeActivate / ErrorAck. A
method whose pin is not wired answers ``BadNotSupported``. The PLC object's Run / Stop /
ResetFault are the gateway's commands, through the same door.

The mode methods (SetMode, StartPretuning, StartFineTuning) answer once the block took the
command (``comm.mode_command``): Good when its State shows the mode; ``BadInvalidState`` when
it cannot take it (the program's task not in RUN, ManualEnable or Reset holding the block, an
error the block answered with); ``BadTimeout`` when it did not take it within 0.5 s (the
command is then withdrawn, so it never acts later). Never Good for a command the block did
not take.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Coroutine, Mapping, Sequence
from typing import Any

from asyncua import ua

from ...image.tags import WriteRejected
from ...image.tagspec import TagSpec
from ..ack import WriteDoor
from ..mode_command import ModeCommander, ModeResult
from .access import CALL, CALL_PLC, WRITE, WRITE_SYSTEM
from .model import IEC_VARIANT, MethodBinding

__all__ = ["MethodGate", "WriteGate", "status_for"]

log = logging.getLogger("plc_runtime.comm.opcua")

_S = ua.StatusCodes
_REASON_STATUS = {
    "unknown": _S.BadNodeIdUnknown,
    "access": _S.BadNotWritable,
    "type": _S.BadTypeMismatch,
    "range": _S.BadOutOfRange,
    "nan": _S.BadOutOfRange,
    "busy": _S.BadResourceUnavailable,
    "timeout": _S.BadTimeout,
    "offline": _S.BadResourceUnavailable,
}
_MODE_STATUS = {
    "taken": _S.Good,
    "not_running": _S.BadInvalidState,
    "locked": _S.BadInvalidState,
    "refused": _S.BadInvalidState,
    "timeout": _S.BadTimeout,
}
_MODE_METHODS = {"SetMode": None, "StartPretuning": 1, "StartFineTuning": 2}


def status_for(reason: str) -> int:
    """The OPC UA status code for a ``WriteRejected`` reason."""
    return _REASON_STATUS.get(reason, _S.BadInvalidArgument)


def _python_value(spec: TagSpec, dv: ua.DataValue) -> tuple[bool | int | float | None, int]:
    """(value, 0) or (None, status) for a written DataValue against the tag's DataType."""
    if dv.StatusCode is not None and not dv.StatusCode.is_good():
        return None, _S.BadWriteNotSupported  # clients may not write a quality
    var = dv.Value
    if var is None or var.VariantType != IEC_VARIANT[spec.type] or var.is_array:
        return None, _S.BadTypeMismatch
    value = var.Value
    if isinstance(value, list | tuple) or value is None:
        return None, _S.BadTypeMismatch
    return value, 0


class WriteGate:
    """Turns a Write request into one ``gateway.submit`` (or refuses it as a whole)."""

    def __init__(
        self,
        door: WriteDoor,
        node_tags: Mapping[ua.NodeId, TagSpec],
        exists: Callable[[ua.NodeId], bool] | None = None,
    ) -> None:
        self.door = door
        self.node_tags = node_tags
        # whether a node that is not a tag exists at all (BadNodeIdUnknown if not)
        self.exists = exists or (lambda _nodeid: True)

    async def write(
        self, rights: frozenset[str], nodes: Sequence[ua.WriteValue], who: str = ""
    ) -> list[ua.StatusCode]:
        codes: list[int] = []
        pairs: list[tuple[str, bool | int | float]] = []
        item_tags: list[str | None] = []
        for wv in nodes:
            code, tag = self._check_item(rights, wv)
            codes.append(code)
            item_tags.append(tag)
            if code == 0 and tag is not None:
                value, _ = _python_value(self.node_tags[wv.NodeId], wv.Value)
                assert value is not None
                pairs.append((tag, value))
        if not nodes:
            return []
        if all(c == 0 for c in codes):
            try:
                await self.door.write(pairs, source="opcua")
                log.info("OPC UA write by %s: %s", who or "?", dict(pairs))
                return [ua.StatusCode() for _ in nodes]
            except WriteRejected as exc:
                codes = [
                    status_for(exc.errors[t][0]) if t is not None and t in exc.errors else 0
                    for t in item_tags
                ]
        refused = [ua.StatusCode(c) if c else ua.StatusCode(_S.BadRequestNotAllowed) for c in codes]
        log.info(
            "OPC UA write by %s refused, nothing changed: %s",
            who or "?",
            ", ".join(
                f"{wv.NodeId.to_string()}={s.name}" for wv, s in zip(nodes, refused, strict=True)
            ),
        )
        return refused

    @staticmethod
    def may_write(rights: frozenset[str], spec: TagSpec) -> bool:
        """Whether a user with ``rights`` may write ``spec`` (declared writable or not)."""
        return spec.writable and (WRITE_SYSTEM if spec.system else WRITE) in rights

    def _check_item(self, rights: frozenset[str], wv: ua.WriteValue) -> tuple[int, str | None]:
        spec = self.node_tags.get(wv.NodeId)
        if spec is None:
            if not self.exists(wv.NodeId):
                return _S.BadNodeIdUnknown, None
            # not a tag: server objects, folders, properties are not writable by clients
            return _S.BadNotWritable, None
        if wv.AttributeId != ua.AttributeIds.Value:
            return _S.BadNotWritable, None
        if wv.IndexRange:
            return _S.BadIndexRangeInvalid, None
        if not spec.writable:
            return _S.BadNotWritable, None
        if not self.may_write(rights, spec):
            return _S.BadUserAccessDenied, None
        _, code = _python_value(spec, wv.Value)
        return code, spec.name if code == 0 else None


class MethodGate:
    """Runs the PLC's and the function blocks' methods for a user with some rights."""

    def __init__(
        self,
        door: WriteDoor,
        methods: Mapping[ua.NodeId, MethodBinding],
        program_tasks: Mapping[str, str] | None = None,
    ) -> None:
        self.door = door
        self.methods = methods
        self.modes = ModeCommander(door, program_tasks or {})

    def handles(self, method_id: ua.NodeId) -> bool:
        return method_id in self.methods

    def may_call(self, rights: frozenset[str], method_id: ua.NodeId) -> bool:
        binding = self.methods[method_id]
        return (CALL_PLC if binding.instance is None else CALL) in rights

    async def call(
        self, rights: frozenset[str], req: ua.CallMethodRequest, who: str = ""
    ) -> ua.CallMethodResult:
        res = ua.CallMethodResult()
        binding = self.methods[req.MethodId]
        args = list(req.InputArguments or [])
        res.InputArgumentResults = [ua.StatusCode() for _ in args]
        if req.ObjectId != binding.object_id:
            res.StatusCode = ua.StatusCode(_S.BadMethodInvalid)
            return res
        if not self.may_call(rights, req.MethodId):
            res.StatusCode = ua.StatusCode(_S.BadUserAccessDenied)
            return res
        want = 1 if binding.name == "SetMode" else 0
        if len(args) < want:
            res.StatusCode = ua.StatusCode(_S.BadArgumentsMissing)
            return res
        if len(args) > want:
            res.StatusCode = ua.StatusCode(_S.BadTooManyArguments)
            return res
        if binding.instance is None:
            what = {"Run": "run", "Stop": "stop", "ResetFault": "reset"}[binding.name]
            return await self._submit(res, self.door.command(what), binding, who)
        if want and (args[0].VariantType != ua.VariantType.Int32 or args[0].is_array):
            res.StatusCode = ua.StatusCode(_S.BadInvalidArgument)
            res.InputArgumentResults = [ua.StatusCode(_S.BadTypeMismatch)]
            return res
        writes = self._pin_writes(binding, args[0].Value if want else None)
        if writes is None:
            res.StatusCode = ua.StatusCode(_S.BadNotSupported)
            return res
        if binding.name in _MODE_METHODS:
            mode = _MODE_METHODS[binding.name]
            return await self._mode(res, binding, args[0].Value if mode is None else mode, who)
        return await self._submit(  # AcknowledgeError: answered once latched
            res,
            self.door.write(writes, source="opcua", allow_read_only=True),
            binding,
            who,
        )

    @staticmethod
    def _pin_writes(binding: MethodBinding, mode: int | None) -> dict[str, object] | None:
        inst = binding.instance
        assert inst is not None
        if binding.name == "AcknowledgeError":
            ack = inst.pin("ErrorAck")
            return None if ack is None else {ack: True}
        mode_tag, activate = inst.pin("Mode"), inst.pin("ModeActivate")
        if mode_tag is None or activate is None:
            return None
        value = {"StartPretuning": 1, "StartFineTuning": 2}.get(binding.name, mode)
        return {mode_tag: value, activate: True}

    async def _mode(
        self, res: ua.CallMethodResult, binding: MethodBinding, mode: int, who: str
    ) -> ua.CallMethodResult:
        inst = binding.instance
        assert inst is not None
        name = binding.nodeid.to_string()
        try:
            result: ModeResult = await self.modes.run(inst, mode, source="opcua")
        except WriteRejected as exc:
            mode_pin = inst.pin("Mode")
            if mode_pin in exc.errors:  # the Mode argument was bad
                res.StatusCode = ua.StatusCode(_S.BadInvalidArgument)
                res.InputArgumentResults = [ua.StatusCode(status_for(exc.errors[mode_pin][0]))]
            else:
                res.StatusCode = ua.StatusCode(status_for(next(iter(exc.errors.values()))[0]))
            log.info("OPC UA call %s by %s refused: %s", name, who, exc)
            return res
        res.StatusCode = ua.StatusCode(_MODE_STATUS[result.outcome])
        if result.taken:
            log.info("OPC UA call %s(%d) by %s: taken", name, mode, who or "?")
        else:
            log.info("OPC UA call %s(%d) by %s refused (%s): %s", name, mode, who or "?",
                     res.StatusCode.name, result.reason)
        return res

    async def _submit(
        self,
        res: ua.CallMethodResult,
        action: Coroutine[Any, Any, object],
        binding: MethodBinding,
        who: str,
    ) -> ua.CallMethodResult:
        try:
            await action
        except WriteRejected as exc:
            res.StatusCode = ua.StatusCode(status_for(next(iter(exc.errors.values()))[0]))
            log.info("OPC UA call %s by %s refused: %s", binding.nodeid.to_string(), who, exc)
            return res
        log.info("OPC UA call %s by %s", binding.nodeid.to_string(), who or "?")
        return res

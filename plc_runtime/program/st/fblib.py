"""The function blocks an ST program may instantiate: the IEC standard FBs and the
project's PIDCompact and FuzzyPID, each as a signature (for the checker) and an adapter
class (for the generated code).

An adapter holds the Python block of ``plc_runtime.blocks`` and shows its pins as
attributes with ST types: TIME pins are milliseconds (the blocks count seconds), and the
timers take ``dt`` from the program's ``Env`` (the scan's ``ctx.dt_s``). A call passes
the inputs given as keywords; inputs left out keep their value, as in IEC.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ...blocks.fuzzy_pid import FuzzyPID, FuzzyPIDInputs, FuzzyPIDParams
from ...blocks.iec_counters import CTD, CTU, CTUD
from ...blocks.iec_logic import F_TRIG, R_TRIG, RS, SR
from ...blocks.iec_timers import TOF, TON, TP
from ...blocks.pid_compact import PIDCompact, PIDCompactParams, PIDInputs, PIDOutputs
from .sttypes import BOOL, REAL, TIME, Elem, Ty


class Env:
    """What the blocks of one program instance share: the scan's time step, seconds."""

    __slots__ = ("dt",)

    def __init__(self) -> None:
        self.dt = 0.0


@dataclass(frozen=True)
class FbSig:
    name: str
    inputs: dict[str, Ty]
    outputs: dict[str, Ty]
    params: dict[str, Ty]  # what an initialiser (name := value, ...) may set
    factory: Callable[[Env, dict[str, Any]], Any]

    def pin(self, name: str) -> tuple[str, Ty, str] | None:
        """(spelling, type, 'in' or 'out') of a pin, case-insensitive; outputs win."""
        for kind, table in (("out", self.outputs), ("in", self.inputs)):
            for p, t in table.items():
                if p.upper() == name.upper():
                    return p, t, kind
        return None


class _Timer:
    __slots__ = ("ET", "IN", "PT", "Q", "_b", "_env")

    def __init__(self, env: Env, block: Any, PT: int = 0) -> None:
        self._env, self._b = env, block
        self.IN, self.PT, self.Q, self.ET = False, PT, False, 0

    def __call__(self, IN: bool | None = None, PT: int | None = None) -> None:
        if IN is not None:
            self.IN = IN
        if PT is not None:
            self.PT = PT
        b = self._b
        self.Q = b.step(IN=self.IN, PT=self.PT / 1000.0, dt=self._env.dt)
        self.ET = round(b.ET * 1000.0)


def _timer(cls: type) -> Callable[[Env, dict[str, Any]], Any]:
    def make(env: Env, init: dict[str, Any]) -> _Timer:
        return _Timer(env, cls(), **init)
    return make


def _plain(cls: type) -> Callable[[Env, dict[str, Any]], Any]:
    """Blocks without time whose pins are already attributes (R_TRIG, CTU, SR ...)."""
    def make(env: Env, init: dict[str, Any]) -> Any:
        return cls(**init)
    return make


class _PID:
    """PIDCompact: the input pins kept as one PIDInputs, the outputs copied after a call."""

    def __init__(self, env: Env, params: PIDCompactParams) -> None:
        self._env, self._b = env, PIDCompact(params)
        self._inp = PIDInputs()
        for f, v in zip(PIDOutputs._fields, (0.0, 0.0, 0, False, False, False, False, False,
                                            0, False, 0, 0, 3, 0, 0, 0.0, 0.0, 0.0, 0.0),
                        strict=True):
            setattr(self, f, v)
        for f, v in self._inp._asdict().items():
            if f != "Mode":
                setattr(self, f, v)

    def __call__(self, **given: Any) -> None:
        if given:
            self._inp = self._inp._replace(**given)
        out = self._b.step(self._inp, self._env.dt)
        for f, v in zip(PIDOutputs._fields, out, strict=True):
            setattr(self, f, v)
        for f, v in given.items():
            if f != "Mode":
                setattr(self, f, v)


class _Fuzzy:
    def __init__(self, env: Env, params: FuzzyPIDParams) -> None:
        self._env, self._b = env, FuzzyPID(params)
        self._inp = FuzzyPIDInputs()
        for f in _FUZZY_OUT:
            setattr(self, f, False if _FUZZY_OUT[f] == BOOL else 0.0)
        for f in _FUZZY_IN:
            setattr(self, f, getattr(self._inp, f))

    def __call__(self, **given: Any) -> None:
        if given:
            self._inp = dataclasses.replace(self._inp, **given)
            for f, v in given.items():
                setattr(self, f, v)
        out = self._b.step(self._inp, self._env.dt)
        for f in _FUZZY_OUT:
            setattr(self, f, getattr(out, f))


def _st_type(py: Any) -> Ty | None:
    if py is bool:
        return BOOL
    if py is float:
        return REAL
    if py is int:
        return Elem("DINT")
    return None


def _fields(cls: type) -> dict[str, Ty]:
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls) if dataclasses.is_dataclass(cls) else ():
        t = _st_type(hints[f.name])
        if t is not None:
            out[f.name] = t
    return out


_PID_IN: dict[str, Ty] = {"Setpoint": REAL, "Input": REAL, "Input_PER": REAL,
                          "Disturbance": REAL, "ManualEnable": BOOL, "ManualValue": REAL,
                          "ErrorAck": BOOL, "Reset": BOOL, "ModeActivate": BOOL,
                          "Mode": Elem("INT")}
_PID_OUT: dict[str, Ty] = {
    f: (BOOL if f in ("Output_PWM", "SetpointLimit_H", "SetpointLimit_L", "InputWarning_H",
                      "InputWarning_L", "Error")
        else Elem("DWORD") if f in ("ErrorBits", "Warning")
        else Elem("INT") if f in ("Output_PER", "State", "Mode", "SUT_State", "TIR_State")
        else REAL)
    for f in PIDOutputs._fields
}
_FUZZY_IN: dict[str, Ty] = {"setpoint": REAL, "pv": REAL, "manual_enable": BOOL,
                            "manual_value": REAL, "fuzzy_enable": BOOL, "reset": BOOL}
_FUZZY_OUT: dict[str, Ty] = {
    f.name: (BOOL if f.type in ("bool", bool) else REAL)
    for f in dataclasses.fields(typing.cast(Any, __import__(
        "plc_runtime.blocks.fuzzy_pid", fromlist=["FuzzyPIDOutputs"]).FuzzyPIDOutputs))
}

_INT = Elem("INT")
LIBRARY: dict[str, FbSig] = {
    "TON": FbSig("TON", {"IN": BOOL, "PT": TIME}, {"Q": BOOL, "ET": TIME}, {"PT": TIME},
                 _timer(TON)),
    "TOF": FbSig("TOF", {"IN": BOOL, "PT": TIME}, {"Q": BOOL, "ET": TIME}, {"PT": TIME},
                 _timer(TOF)),
    "TP": FbSig("TP", {"IN": BOOL, "PT": TIME}, {"Q": BOOL, "ET": TIME}, {"PT": TIME},
                _timer(TP)),
    "R_TRIG": FbSig("R_TRIG", {"CLK": BOOL}, {"Q": BOOL}, {}, _plain(R_TRIG)),
    "F_TRIG": FbSig("F_TRIG", {"CLK": BOOL}, {"Q": BOOL}, {}, _plain(F_TRIG)),
    "CTU": FbSig("CTU", {"CU": BOOL, "R": BOOL, "PV": _INT}, {"Q": BOOL, "CV": _INT},
                 {"PV": _INT}, _plain(CTU)),
    "CTD": FbSig("CTD", {"CD": BOOL, "LD": BOOL, "PV": _INT}, {"Q": BOOL, "CV": _INT},
                 {"PV": _INT}, _plain(CTD)),
    "CTUD": FbSig("CTUD", {"CU": BOOL, "CD": BOOL, "R": BOOL, "LD": BOOL, "PV": _INT},
                  {"QU": BOOL, "QD": BOOL, "CV": _INT}, {"PV": _INT}, _plain(CTUD)),
    "SR": FbSig("SR", {"S1": BOOL, "R": BOOL}, {"Q1": BOOL}, {}, _plain(SR)),
    "RS": FbSig("RS", {"S": BOOL, "R1": BOOL}, {"Q1": BOOL}, {}, _plain(RS)),
    "PIDCOMPACT": FbSig("PIDCompact", _PID_IN, _PID_OUT, _fields(PIDCompactParams),
                        lambda env, init: _PID(env, PIDCompactParams(**init))),
    "FUZZYPID": FbSig("FuzzyPID", _FUZZY_IN, _FUZZY_OUT, _fields(FuzzyPIDParams),
                      lambda env, init: _Fuzzy(env, FuzzyPIDParams(**init))),
}

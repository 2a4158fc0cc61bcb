"""The ``sim`` I/O driver: the simulated spray plant between the process image and the PLC.

At each input latch the driver advances the plant (``sim_plant.spray``) by the engine's
``dt_s`` with the actuator commands of the previous scan held, reads the pressure
transducer and the flowmeter (lag, seeded noise, injected faults, S7 raw words), takes the
robot's ground speed from its profile, and writes it all into input tags. After the
programs ran it takes the actuator commands (pump speed, section valves, bypass) from
output tags. It uses only the ``t_s``/``dt_s`` the engine passes, so a run on the virtual
clock and one in real time are the same code and, with the same seed, the same numbers.

Tags (``Params.tags``; defaults are the names of the default project):

=====================  ============  ===  =============================================
name                   type          dir  meaning
=====================  ============  ===  =============================================
spray.pressure_pv      REAL bar      in   pressure reading, scaled from the raw word
spray.flow_pv          REAL L/min    in   flow reading, scaled from the raw word (>= 0)
spray.pump_speed       REAL %        out  pump speed command
io.pressure_raw        INT           in   transducer word, 0..27648, 32767 = wire break
io.flow_raw            INT           in   flowmeter word, 0..27648, 32767 = wire break
robot.speed            REAL km/h     in   ground speed from the speed profile
spray.section_1..N     BOOL          out  section valve commands, TRUE = open
spray.bypass_pct       REAL %        out  bypass valve opening
sim.fault_pressure     INT           cl   fault code of the transducer (see SensorFault)
sim.fault_flow         INT           cl   fault code of the flowmeter
sim.clog_nozzle        INT           cl   nozzle 1..N that ``sim.clog_pct`` sets, 0 = all
sim.clog_pct           REAL %        cl   clogging of that nozzle (0 clean .. 100 blocked)
sim.speed_cmd          REAL km/h     cl   new ground speed, reached at speed_accel_kmh_s
sim.pressure_true      REAL bar      in   true line pressure (for trends and tests)
sim.flow_true          REAL L/min    in   true boom flow
sim.pump_speed_actual  REAL %        in   actual pump speed (after the drive lag)
sim.rate_true          REAL L/ha     in   true application rate over the open width
=====================  ============  ===  =============================================

``in``: the driver writes it each latch. ``out``: a program (or a client) writes it, the
driver reads it.
``cl``: written by clients (HMI, scenario runner); the driver acts when the value changes
and writes the fault codes back when a fault is set through a method.

Binding: the three tags that make a loop (pressure, flow, pump speed) must exist. A tag
named explicitly in ``io.params.tags`` must exist. Any other default tag is bound when the
project declares it; set a name to "" to never bind it. A tag of the wrong type is refused.

Faults: ``faults()`` names the tags of a sensor with a wire break (the S7 module's own
diagnosis); a stuck or drifting sensor looks healthy to a PLC, so it is reported only
with ``report_all_faults``.

Scripting (the scenario runner, on the virtual clock, between scans): ``set_fault``,
``set_clog``, ``set_speed_profile``, ``set_speed``, ``set_bypass``, ``settle`` (jump to the
steady state of the current commands); the true plant values are in ``outputs``,
``state``, ``sensors``, ``speed_kmh``, ``rate_l_per_ha``.
"""

from __future__ import annotations

import logging
import math
import operator
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from sim_plant.ground import SpeedProfile, application_rate_l_per_ha, as_profile
from sim_plant.sensors import (
    RAW_NOMINAL,
    FlowmeterParams,
    NoiseSource,
    SensorFault,
    SensorParams,
    SensorState,
    sensor_step,
    set_fault,
)
from sim_plant.spray import (
    SprayInputs,
    SprayOutputs,
    SprayPlant,
    SprayPlantParams,
    SprayState,
    steady_state,
)

from ..image.iectypes import IecType
from ..image.tags import BoolHandle, FloatHandle, Handle, ProcessImage
from . import IODriver

log = logging.getLogger("plc_runtime.io.sim")

__all__ = ["SimDriver", "SimTags"]

_REQUIRED = ("pressure_pv", "flow_pv", "pump_speed")
_KINDS: dict[str, str] = {
    "pressure_pv": "real",
    "flow_pv": "real",
    "pump_speed": "real",
    "pressure_raw": "int",
    "flow_raw": "int",
    "robot_speed": "real",
    "bypass": "real",
    "fault_pressure": "int",
    "fault_flow": "int",
    "clog_nozzle": "int",
    "clog_pct": "real",
    "speed_cmd": "real",
    "pressure_true": "real",
    "flow_true": "real",
    "pump_speed_actual": "real",
    "rate_true": "real",
}
_WRITES = {
    "pressure_pv",
    "flow_pv",
    "pressure_raw",
    "flow_raw",
    "robot_speed",
    "fault_pressure",
    "fault_flow",
    "pressure_true",
    "flow_true",
    "pump_speed_actual",
    "rate_true",
}
_SENSORS = ("pressure", "flow")
_EXTRAS = ("robot_speed", "pressure_true", "flow_true", "pump_speed_actual", "rate_true")


@dataclass(frozen=True)
class SimTags:
    """Tag names the driver binds (see the module docstring). "" = do not bind."""

    pressure_pv: str = "spray.pressure_pv"
    flow_pv: str = "spray.flow_pv"
    pump_speed: str = "spray.pump_speed"
    pressure_raw: str = "io.pressure_raw"
    flow_raw: str = "io.flow_raw"
    robot_speed: str = "robot.speed"
    sections: tuple[str, ...] | None = None  # None: spray.section_1 .. spray.section_N
    bypass: str = "spray.bypass_pct"
    fault_pressure: str = "sim.fault_pressure"
    fault_flow: str = "sim.fault_flow"
    clog_nozzle: str = "sim.clog_nozzle"
    clog_pct: str = "sim.clog_pct"
    speed_cmd: str = "sim.speed_cmd"
    pressure_true: str = "sim.pressure_true"
    flow_true: str = "sim.flow_true"
    pump_speed_actual: str = "sim.pump_speed_actual"
    rate_true: str = "sim.rate_true"


def _kind_ok(typ: IecType, kind: str) -> bool:
    if kind == "real":
        return typ.is_float
    if kind == "bool":
        return typ is IecType.BOOL
    return typ in (IecType.INT, IecType.DINT)


_KIND_TEXT = {"real": "REAL or LREAL", "bool": "BOOL", "int": "INT or DINT"}


class SimDriver(IODriver):
    @dataclass(frozen=True)
    class Params:
        """``io.params`` of the ``sim`` driver.

        Parameters
        ----------
        plant : the spray plant (pump, pipe, bypass, relief, boom, valves); defaults: the
            small robot of ``sim_plant.spray``.
        pressure_sensor, flow_sensor : transducer ranges (raw 0..27648), lag, noise, drift.
        speed_profile : ground speed breakpoints ``[[t_s, speed_kmh], ...]`` from the start.
        speed_accel_kmh_s : acceleration used when ``sim.speed_cmd`` or ``set_speed`` changes
            the speed.
        seed : seed of the sensor noise (same seed, same readings).
        report_all_faults : also report stuck and drifting sensors in ``faults()``.
        initial_pressure_bar, initial_pump_speed_pct : the plant's state at start.
        tags : the tag names bound.
        """

        plant: SprayPlantParams = field(default_factory=SprayPlantParams)
        pressure_sensor: SensorParams = field(default_factory=SensorParams)
        flow_sensor: FlowmeterParams = field(default_factory=FlowmeterParams)
        speed_profile: tuple[tuple[float, float], ...] = ((0.0, 0.0), (2.0, 2.0))
        speed_accel_kmh_s: float = 1.0
        seed: int = 1
        report_all_faults: bool = False
        initial_pressure_bar: float = 0.0
        initial_pump_speed_pct: float = 0.0
        tags: SimTags = field(default_factory=SimTags)

        def __post_init__(self) -> None:
            SpeedProfile(self.speed_profile)  # raises ValueError with the reason
            if self.speed_accel_kmh_s <= 0:
                raise ValueError("speed_accel_kmh_s must be > 0")
            if not 0.0 <= self.initial_pump_speed_pct <= 100.0:
                raise ValueError("initial_pump_speed_pct must be within 0..100")
            if self.initial_pressure_bar < 0:
                raise ValueError("initial_pressure_bar must be >= 0")
            n = len(self.plant.boom.sections)
            if self.tags.sections is not None and len(self.tags.sections) != n:
                raise ValueError(
                    f"tags.sections lists {len(self.tags.sections)} tag(s) but the boom has "
                    f"{n} section(s); list one tag per section"
                )

    params: Params

    def __init__(self, params: Params | None = None) -> None:
        super().__init__(params if params is not None else SimDriver.Params())
        p = self.params
        self.plant = SprayPlant(p.plant)
        pump0 = p.initial_pump_speed_pct / 100.0
        self.state: SprayState = self.plant.initial_state(p.initial_pressure_bar, pump0, 1.0)
        self._sections: tuple[bool, ...] = (True,) * self.plant.sections
        self._bypass = p.plant.bypass.opening
        self._clog: list[float] = [0.0] * p.plant.boom.nozzle_count
        self._inputs: SprayInputs = self.plant.inputs(
            p.initial_pump_speed_pct, self._sections, self._bypass, tuple(self._clog)
        )
        self.outputs: SprayOutputs = self.plant.outputs(self.state, self._inputs)
        seed_p, seed_q = np.random.SeedSequence(p.seed).spawn(2)
        self._noise_p, self._noise_q = NoiseSource(seed_p), NoiseSource(seed_q)
        self._sp, self._sq = p.pressure_sensor, p.flow_sensor
        self._ps = SensorState(self.outputs.pressure_bar)
        self._qs = SensorState(self.outputs.boom_flow_lpm)
        self._scale_p = (p.pressure_sensor.hi - p.pressure_sensor.lo) / RAW_NOMINAL
        self._scale_q = (p.flow_sensor.hi - p.flow_sensor.lo) / RAW_NOMINAL
        self._profile = SpeedProfile(p.speed_profile)
        self.time_s = 0.0
        self.speed_kmh = self._profile.speed_kmh(0.0)
        self._faults: frozenset[str] = frozenset()
        self._h: dict[str, Handle[Any]] = {}
        self._section_h: list[tuple[int, BoolHandle]] = []
        self._seen: dict[str, bool | int | float] = {}
        self._controls: list[tuple[str, Handle[Any]]] = []
        self._bypass_h: Handle[Any] | None = None
        self._width = [p.plant.boom.section_width_m(j) for j in range(self.plant.sections)]
        self._width_key: tuple[float, ...] | None = None
        self._open_width = 0.0
        # the per-scan fast paths over the image's memoryviews (see _bind_cells)
        self._watch: list[tuple[Any, Callable[[Any], Any]]] = []
        self._watched: list[Any] = []
        self._stores: list[tuple[Any, int, int]] = []
        self._store_h: list[tuple[Handle[Any], int]] = []
        self._want_rate = False
        self._sec_mv: Any = None
        self._sec_get: Callable[[Any], Any] | None = None
        self._sec_raw: Any = None
        self._cmd_cell: tuple[Any, int] = (None, 0)
        self._bypass_cell: tuple[Any, int] | None = None

    # --- binding ---

    def bind(self, image: ProcessImage) -> None:
        tags = self.params.tags
        defaults = SimTags()
        n_sec = self.plant.sections
        default_sections = tuple(f"spray.section_{j + 1}" for j in range(n_sec))
        wanted: list[tuple[str, str, str, bool]] = []  # (key, tag, kind, must exist)
        for f in fields(SimTags):
            if f.name == "sections":
                continue
            name = getattr(tags, f.name)
            if not name:
                if f.name in _REQUIRED:
                    raise LookupError(f"sim driver: tags.{f.name} must name a tag")
                continue
            explicit = name != getattr(defaults, f.name)
            wanted.append((f.name, name, _KINDS[f.name], f.name in _REQUIRED or explicit))
        sec_names = tags.sections if tags.sections is not None else default_sections
        for j, name in enumerate(sec_names):
            if name:
                wanted.append((f"section_{j + 1}", name, "bool", tags.sections is not None))
        layout = image.layout
        bound: list[str] = []
        for key, name, kind, must in wanted:
            if name not in layout:
                if must:
                    raise LookupError(
                        f"sim driver: tag '{name}' (tags.{key}) is not declared in the "
                        f"project; declare it, or name another tag in io.params.tags.{key}"
                    )
                continue
            typ = layout.specs[name].type
            if not _kind_ok(typ, kind):
                raise TypeError(
                    f"sim driver: tag '{name}' (tags.{key}) must be {_KIND_TEXT[kind]}, "
                    f"but it is {typ}"
                )
            self._h[key] = image.handle(name, write=key in _WRITES)
            bound.append(name)
        self._section_h = [
            (j, h)
            for j in range(n_sec)
            if isinstance(h := self._h.get(f"section_{j + 1}"), BoolHandle)
        ]
        for key in ("fault_pressure", "fault_flow", "clog_nozzle", "clog_pct", "speed_cmd"):
            if key in self._h:
                self._seen[key] = self._h[key].value
        self._cmd_pump: FloatHandle = self._h["pump_speed"]  # type: ignore[assignment]
        self._controls = [
            (key, h)
            for key in ("fault_pressure", "fault_flow", "clog_nozzle", "clog_pct", "speed_cmd")
            if (h := self._h.get(key)) is not None
        ]
        self._bypass_h = self._h.get("bypass")
        self._bind_cells()
        # start with the plant matching the commands the image holds, not a transient
        self.write_outputs()
        valves = tuple(1.0 if c else 0.0 for c in self._sections)
        self.state = self.state._replace(valve_open=valves)
        log.info("sim driver bound %d tag(s): %s", len(bound), ", ".join(bound))

    def _bind_cells(self) -> None:
        """The scan's reads and writes as memoryview items (a handle's property costs more
        than the store itself): the client controls read per dtype group in one C call,
        the section commands likewise, the inputs stored as ``mv[i] = value``."""
        groups: dict[int, tuple[Any, list[int]]] = {}
        for _key, h in self._controls:
            mv, i = h.cell
            groups.setdefault(id(mv), (mv, []))[1].append(i)
        self._watch = [(mv, operator.itemgetter(*idx)) for mv, idx in groups.values()]
        self._watched = [get(mv) for mv, get in self._watch]
        roles = ("pressure_pv", "flow_pv", "pressure_raw", "flow_raw", *_EXTRAS)
        self._store_h = [
            (hs, k) for k, role in enumerate(roles) if (hs := self._h.get(role)) is not None
        ]
        self._stores = [(*h.cell, k) for h, k in self._store_h]
        self._want_rate = "rate_true" in self._h
        mvs = {id(h.cell[0]) for _j, h in self._section_h}
        if len(mvs) == 1:
            self._sec_mv = self._section_h[0][1].cell[0]
            self._sec_get = operator.itemgetter(*(h.cell[1] for _j, h in self._section_h))
        else:
            self._sec_mv, self._sec_get = None, None
        self._sec_raw = None
        self._cmd_cell = self._cmd_pump.cell
        self._bypass_cell = self._bypass_h.cell if self._bypass_h is not None else None

    def bound_tags(self) -> dict[str, str]:
        """Which tag each role is bound to (role -> tag name)."""
        return {key: h.name for key, h in self._h.items()}

    # --- the scan ---

    def read_inputs(self, t_s: float, dt_s: float) -> None:
        self.time_s = t_s
        watched = self._watched
        for g, (mv, get) in enumerate(self._watch):
            now = get(mv)
            if now != watched[g]:
                watched[g] = now
                self._poll_controls()
        self.state, out = self.plant.step(self.state, self._inputs, dt_s)
        self.outputs = out
        sp, sq = self._sp, self._sq
        ps = sensor_step(sp, self._ps, out.pressure_bar, self._noise_p.next(), dt_s)
        qs = sensor_step(sq, self._qs, out.boom_flow_lpm, self._noise_q.next(), dt_s)
        self._ps, self._qs = ps, qs
        speed = self.speed_kmh = self._profile.speed_kmh(t_s)
        v = (
            # scaled as NORM_X/SCALE_X would (see sim_plant.sensors.decode_raw)
            sp.lo + self._scale_p * ps.raw,
            sq.lo + self._scale_q * qs.raw,
            ps.raw,
            qs.raw,
            speed,
            out.pressure_bar,
            out.boom_flow_lpm,
            out.pump_speed_pct,
            self.rate_l_per_ha if self._want_rate else 0.0,
        )
        try:
            for mv, i, k in self._stores:
                mv[i] = v[k]
        except (OverflowError, TypeError, ValueError):
            # a value a REAL cannot hold (stored as inf), an INT out of range: the handles
            # store or refuse it as they would for a program
            for h, k in self._store_h:
                h.value = v[k]

    def _poll_controls(self) -> None:
        seen = self._seen
        for key, h in self._controls:
            v = h.value
            if v != seen[key]:
                seen[key] = v
                self._control(key)

    def write_outputs(self) -> None:
        i = self._inputs
        mv, k = self._cmd_cell
        cmd = mv[k]
        if not math.isfinite(cmd):
            cmd = 0.0
        sections = i.sections
        raw = self._sec_get(self._sec_mv) if self._sec_get is not None else None
        if raw is None or raw != self._sec_raw:
            self._sec_raw = raw
            for j, h in self._section_h:
                if h.value != sections[j]:
                    now = list(sections)
                    for k, hk in self._section_h:
                        now[k] = hk.value
                    sections = self._sections = tuple(now)
                    break
        bypass = i.bypass_open
        if self._bypass_cell is not None:
            mv, k = self._bypass_cell
            b = mv[k]
            if math.isfinite(b):
                bypass = self._bypass = min(1.0, max(0.0, b / 100.0))
        # same tuples when only the pump command changed: the plant keeps its cached constants
        if cmd != i.pump_cmd_pct or sections is not i.sections or bypass != i.bypass_open:
            self._inputs = tuple.__new__(SprayInputs, (cmd, sections, bypass, i.clog))

    def faults(self) -> frozenset[str]:
        return self._faults

    # --- scripting: faults, clogging, speed ---

    def settle(self) -> SprayOutputs:
        """Jump to the steady state of the commands held now (pump at its command, valves at
        theirs, sensors caught up): a scenario can start at an operating point."""
        i = self._inputs
        out = steady_state(self.plant, i)
        valves = tuple(1.0 if c else 0.0 for c in i.sections)
        p = out.pressure_bar
        self.state = SprayState(out.pump_speed_pct / 100.0, p, valves, p, 0.0)
        self.outputs = out
        self._ps = self._ps._replace(lagged=p)
        self._qs = self._qs._replace(lagged=out.boom_flow_lpm)
        return out

    @property
    def sensors(self) -> dict[str, SensorState]:
        """The state of each sensor (``"pressure"``, ``"flow"``): lag, fault, raw word."""
        return {"pressure": self._ps, "flow": self._qs}

    def set_fault(self, sensor: str, fault: SensorFault | int) -> None:
        """Inject (or clear with NONE) a fault of the ``"pressure"`` or ``"flow"`` sensor."""
        if sensor not in _SENSORS:
            raise ValueError(f"unknown sensor '{sensor}'; use 'pressure' or 'flow'")
        try:
            code = SensorFault(int(fault))
        except ValueError:
            codes = ", ".join(f"{f.value} {f.name}" for f in SensorFault)
            raise ValueError(f"unknown sensor fault {fault!r}; use one of {codes}") from None
        if sensor == "pressure":
            self._ps = set_fault(self._ps, code)
        else:
            self._qs = set_fault(self._qs, code)
        key = f"fault_{sensor}"
        h = self._h.get(key)
        if h is not None:
            h.value = int(code)
            self._seen[key] = h.value
        self._update_faults()

    def sensor_fault(self, sensor: str) -> SensorFault:
        return (self._ps if sensor == "pressure" else self._qs).fault

    def set_clog(
        self,
        fraction: float,
        nozzles: Iterable[int] | None = None,
        section: int | None = None,
    ) -> None:
        """Set the clogging fraction (0 clean .. 1 blocked) of nozzles numbered from 1,
        of all nozzles of ``section`` (numbered from 1), or of every nozzle."""
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"a clogging fraction must be within 0..1, not {fraction}")
        count = len(self._clog)
        if section is not None:
            secs = self.params.plant.boom.sections
            if not 1 <= section <= len(secs):
                raise ValueError(f"section must be within 1..{len(secs)}, not {section}")
            first = sum(secs[: section - 1]) + 1
            chosen: Sequence[int] = range(first, first + secs[section - 1])
        elif nozzles is None:
            chosen = range(1, count + 1)
        else:
            chosen = list(nozzles)
        for n in chosen:
            if not 1 <= n <= count:
                raise ValueError(f"nozzle numbers run from 1 to {count}, not {n}")
        for n in chosen:
            self._clog[n - 1] = fraction
        self._inputs = self._inputs._replace(clog=tuple(self._clog))

    @property
    def clog(self) -> tuple[float, ...]:
        return self._inputs.clog

    def set_speed_profile(
        self, profile: SpeedProfile | Sequence[Sequence[float]], start_s: float | None = None
    ) -> None:
        """Follow ``profile`` (times relative to ``start_s``, default: now) from now on."""
        start = self.time_s if start_s is None else start_s
        self._profile = as_profile(profile).shifted(start)

    def set_speed(self, speed_kmh: float, accel_kmh_s: float | None = None) -> None:
        """Change to ``speed_kmh``, from the current speed at ``accel_kmh_s``."""
        if not (math.isfinite(speed_kmh) and speed_kmh >= 0.0):
            raise ValueError(f"a ground speed must be >= 0 km/h, not {speed_kmh}")
        accel = self.params.speed_accel_kmh_s if accel_kmh_s is None else accel_kmh_s
        now = self._profile.speed_kmh(self.time_s)
        ramp_s = abs(speed_kmh - now) / accel
        if ramp_s <= 0.0:
            self._profile = SpeedProfile(((self.time_s, speed_kmh),))
        else:
            t = self.time_s
            self._profile = SpeedProfile(((t, now), (t + ramp_s, speed_kmh)))

    @property
    def speed_profile(self) -> SpeedProfile:
        """The profile followed, in engine time."""
        return self._profile

    def set_bypass(self, opening: float) -> None:
        """Bypass opening 0..1 (when no bypass tag commands it; a bound tag wins next scan)."""
        if not 0.0 <= opening <= 1.0:
            raise ValueError(f"the bypass opening must be within 0..1, not {opening}")
        self._bypass = opening
        self._inputs = self._inputs._replace(bypass_open=opening)

    @property
    def open_width_m(self) -> float:
        """Width sprayed now: each section's width times its valve opening."""
        valves = self.state.valve_open
        if valves is not self._width_key:  # the plant keeps one tuple while valves rest
            self._width_key = valves
            self._open_width = sum(w * v for w, v in zip(self._width, valves, strict=True))
        return self._open_width

    @property
    def rate_l_per_ha(self) -> float:
        """True application rate over the open width (0 when standing or all closed)."""
        return application_rate_l_per_ha(
            self.outputs.boom_flow_lpm, self.speed_kmh, self.open_width_m
        )

    # --- internals ---

    def _control(self, key: str) -> None:
        h = self._h[key]
        if key in ("fault_pressure", "fault_flow"):
            sensor = key.removeprefix("fault_")
            code = int(h.value)
            if code not in SensorFault._value2member_map_:
                log.warning("sim driver: %s = %d is not a fault code; ignored", h.name, code)
                return
            self.set_fault(sensor, code)
        elif key in ("clog_nozzle", "clog_pct"):
            pct_h = self._h.get("clog_pct")
            if pct_h is None:
                return
            pct = float(pct_h.value)
            nozzle_h = self._h.get("clog_nozzle")
            nozzle = int(nozzle_h.value) if nozzle_h is not None else 0
            try:
                self.set_clog(min(1.0, max(0.0, pct / 100.0)), None if nozzle == 0 else [nozzle])
            except ValueError as exc:
                log.warning("sim driver: clogging from tags ignored: %s", exc)
        elif key == "speed_cmd":
            v = float(h.value)
            if math.isfinite(v) and v >= 0.0:
                self.set_speed(v)

    def _update_faults(self) -> None:
        names: set[str] = set()
        for sensor, pv_key, raw_key in (
            ("pressure", "pressure_pv", "pressure_raw"),
            ("flow", "flow_pv", "flow_raw"),
        ):
            f = self.sensor_fault(sensor)
            if f is SensorFault.WIRE_BREAK or (
                f is not SensorFault.NONE and self.params.report_all_faults
            ):
                names.update(h.name for k in (pv_key, raw_key) if (h := self._h.get(k)))
        self._faults = frozenset(names)

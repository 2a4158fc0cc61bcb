"""The tag names the spray cascade reads and writes: ``SprayCascade.Params.tags``.

Every default is the default project's name (``hmi_tags.yaml``), so a project that keeps
those names sets nothing; another one renames what it needs::

    params:
      tags:
        enable: boom.enable
        section_switch: boom.s{n}.switch    # {n}: the section number, 1, 2, ...
        pressure_pid: pump_pid               # the PIDCompact's pins: pump_pid.Mode, ...

The section names are patterns with ``{n}`` for the section number (one per entry of
``section_width_m``); the controllers' pins are ``PREFIX.Pin`` (see ``cascade_pins``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

__all__ = ["CascadeTags"]


@dataclass(frozen=True)
class CascadeTags:
    """Tag names, by role. Operator inputs, plant readings, outputs, controllers, alarms."""

    # operator inputs
    enable: str = "spray.enable"
    rate_mode: str = "spray.rate_mode"
    flow_sp: str = "spray.flow_sp"
    rate_sp: str = "spray.rate_sp"
    min_speed: str = "spray.min_speed"
    alarm_ack: str = "spray.alarm_ack"
    section_switch: str = "spray.section_{n}_on"
    pressure_high_limit: str = "spray.pressure_high_limit"
    pressure_low_limit: str = "spray.pressure_low_limit"
    # plant readings
    speed: str = "robot.speed"
    flow_pv: str = "spray.flow_pv"
    pressure_pv: str = "spray.pressure_pv"
    pressure_raw: str = "io.pressure_raw"
    flow_raw: str = "io.flow_raw"
    # outputs and what the cascade shows
    pump_speed: str = "spray.pump_speed"
    section_valve: str = "spray.section_{n}"
    spraying: str = "spray.spraying"
    pressure_sp: str = "spray.pressure_sp"
    flow_target: str = "spray.flow_target"
    flow_ref: str = "spray.flow_ref"
    rate_pv: str = "spray.rate_pv"
    open_width: str = "spray.open_width_m"
    # the controllers' pins: PREFIX.Mode, PREFIX.State, ...
    pressure_pid: str = "pid.pressure"
    flow_pid: str = "pid.flow"
    # alarms (BOOL, written by the program)
    alarm_active: str = "alarm.active"
    alarm_pressure_high: str = "alarm.pressure_high"
    alarm_pressure_low: str = "alarm.pressure_low"
    alarm_flow_deviation: str = "alarm.flow_deviation"
    alarm_sensor_fault: str = "alarm.sensor_fault"
    alarm_pressure_sensor: str = "alarm.pressure_sensor"
    alarm_flow_sensor: str = "alarm.flow_sensor"
    alarm_pressure_loop: str = "alarm.pressure_loop"

    def __post_init__(self) -> None:
        for f in fields(self):
            if not getattr(self, f.name):
                raise ValueError(f"tags.{f.name}: a tag name cannot be empty")
        for name in ("section_switch", "section_valve"):
            if "{n}" not in getattr(self, name):
                raise ValueError(
                    f"tags.{name} must hold '{{n}}' (the section number), "
                    "e.g. 'spray.section_{n}'"
                )

    def section(self, pattern: str, n: int) -> str:
        """The name of section ``n`` (1-based) from ``section_switch`` / ``section_valve``."""
        return pattern.replace("{n}", str(n))

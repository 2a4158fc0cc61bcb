"""The spray cascade's alarms: BOOL tags ``alarm.*`` (the default names; ``CascadeTags``
renames them), delays by TON.

=====================  ===========================================================
alarm.pressure_high    pressure above ``spray.pressure_high_limit`` for the delay
alarm.pressure_low     below ``spray.pressure_low_limit`` while spraying, for the delay
alarm.flow_deviation   flow off its target by more than a fraction (10 %) for 2 s,
                       while spraying
alarm.pressure_sensor  transducer overflow/underflow (wire break); latched by the program
alarm.flow_sensor      flowmeter overflow/underflow; latched by the program
alarm.sensor_fault     either sensor alarm
alarm.pressure_loop    the pressure PID is inactive while spraying is enabled (a failed
                       tuning or another error reaction, or Mode 0): spraying stopped
                       until it runs again (not during a pressure-sensor trip, which
                       says why)
alarm.active           any of the above
=====================  ===========================================================

Process alarms are evaluated at the program's alarm cadence (every few scans: a 1 s delay
does not need 10 ms resolution) and suppressed while their sensor is in fault (a bad
reading raises no process alarm). They come and go with the condition; the sensor alarms
stay until acknowledged.
"""

from __future__ import annotations

from plc_runtime.blocks.iec import TON
from plc_runtime.program import TagBinder

from .cascade_tags import CascadeTags

__all__ = ["CascadeAlarms"]


def _delay(timer: TON, condition: bool, dt: float) -> bool:
    """``timer`` on ``condition``; a timer that is idle (IN was FALSE) and stays so is not
    called, since the call would change nothing (and most alarms are idle most of the time)."""
    if condition or timer.IN:
        return timer(IN=condition, dt=dt)
    return False


class CascadeAlarms:
    """The alarm tags of ``tags`` (``CascadeTags``), with their delays in s."""

    def __init__(
        self,
        io: TagBinder,
        tags: CascadeTags,
        high_delay_s: float,
        low_delay_s: float,
        deviation_delay_s: float,
    ) -> None:
        self.active = io.bool(tags.alarm_active, write=True)
        self.high = io.bool(tags.alarm_pressure_high, write=True)
        self.low = io.bool(tags.alarm_pressure_low, write=True)
        self.deviation = io.bool(tags.alarm_flow_deviation, write=True)
        self.sensor = io.bool(tags.alarm_sensor_fault, write=True)
        self.p_sensor = io.bool(tags.alarm_pressure_sensor, write=True)
        self.q_sensor = io.bool(tags.alarm_flow_sensor, write=True)
        self.loop = io.bool(tags.alarm_pressure_loop, write=True)
        self.p_high_limit = io.real(tags.pressure_high_limit)
        self.p_low_limit = io.real(tags.pressure_low_limit)
        self.t_high = TON(PT=high_delay_s)
        self.t_low = TON(PT=low_delay_s)
        self.t_dev = TON(PT=deviation_delay_s)
        self.state = (False, False, False)
        self.trips = (False, False)
        self.loop_off = False

    def set_trips(self, pressure: bool, flow: bool) -> None:
        """The latched sensor trips of the program (written when they change)."""
        if (pressure, flow) != self.trips:
            self.trips = (pressure, flow)
            self.p_sensor.value = pressure
            self.q_sensor.value = flow
            self.sensor.value = pressure or flow
            self._active()

    def set_loop_inactive(self, inactive: bool) -> None:
        """The pressure PID is inactive while spraying is enabled (written on changes)."""
        if inactive != self.loop_off:
            self.loop_off = inactive
            self.loop.value = inactive
            self._active()

    def step(
        self,
        dt: float,
        pressure_bar: float,
        flow_lpm: float,
        target_lpm: float,
        spraying: bool,
        deviation: float,
    ) -> None:
        """One evaluation, ``dt`` s after the previous one."""
        p_ok = not self.trips[0]
        high = _delay(self.t_high, p_ok and pressure_bar > self.p_high_limit.value, dt)
        low = _delay(self.t_low, p_ok and spraying and pressure_bar < self.p_low_limit.value,
                     dt)
        off = spraying and not self.trips[1] and abs(flow_lpm - target_lpm) > (
            deviation * target_lpm
        )
        dev = _delay(self.t_dev, off, dt)
        state = (high, low, dev)
        if state != self.state:
            self.state = state
            self.high.value = high
            self.low.value = low
            self.deviation.value = dev
            self._active()

    def _active(self) -> None:
        self.active.value = any(self.state) or any(self.trips) or self.loop_off

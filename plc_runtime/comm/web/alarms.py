"""Alarm states for the operator, as WinCC shows them, from the alarm tags' values.

An alarm tag is a BOOL under ``alarm.`` or one of the runtime's own alarm tags
(``plc.fault``, ``plc.retain_error``, ``task.*.fault``, ``task.*.watchdog``). Each one that
came and is not yet both gone and acknowledged is listed with its state:

=====================  ===========================================================
active_unack           came (the tag is TRUE), not acknowledged
active_ack             still TRUE, acknowledged by an operator
cleared_unack          went (FALSE again) before it was acknowledged
=====================  ===========================================================

Gone and acknowledged, it leaves the list. Every change (came, went, acknowledged) goes into
a history of the last ``HISTORY`` events. Times are the snapshots' ``wall_time`` (when the
engine published the scan that showed the change) and the acknowledgement's own time.
Pure: values and times are given.
"""

from __future__ import annotations

import re
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from ...image.iectypes import IecType
from ...image.tagspec import TagSpec

__all__ = ["HISTORY", "AlarmLog", "is_alarm_tag"]

HISTORY = 1000
_SYSTEM = re.compile(r"^(plc\.(fault|retain_error)|task\.[^.]+\.(fault|watchdog))$")


def is_alarm_tag(spec: TagSpec) -> bool:
    return spec.type is IecType.BOOL and (
        spec.name.startswith("alarm.") or bool(_SYSTEM.match(spec.name))
    )


@dataclass
class _Alarm:
    name: str
    came: float
    went: float | None = None
    acked: float | None = None
    acked_by: str = ""

    @property
    def state(self) -> str:
        if self.went is None:
            return "active_ack" if self.acked is not None else "active_unack"
        return "cleared_unack"


class AlarmLog:
    def __init__(self, specs: Iterable[TagSpec]) -> None:
        self.specs = {s.name: s for s in specs if is_alarm_tag(s)}
        self.listed: dict[str, _Alarm] = {}
        self.history: deque[dict[str, object]] = deque(maxlen=HISTORY)
        self._last: dict[str, bool] = {}

    def update(self, values: Mapping[str, object], t: float) -> None:
        """A new scan's values at time ``t``: alarms that came or went."""
        for name in self.specs:
            on = bool(values.get(name))
            if on == self._last.get(name, False):
                continue
            self._last[name] = on
            alarm = self.listed.get(name)
            if on:
                self.listed[name] = _Alarm(name, t)
                self._event(name, "came", t)
            elif alarm is not None:
                alarm.went = t
                self._event(name, "went", t)
                if alarm.acked is not None:
                    del self.listed[name]

    def acknowledge(self, user: str, t: float) -> list[str]:
        """Acknowledge every unacknowledged alarm; returns their names."""
        done = []
        for name, alarm in list(self.listed.items()):
            if alarm.acked is not None:
                continue
            alarm.acked, alarm.acked_by = t, user
            done.append(name)
            self._event(name, "acknowledged", t, user)
            if alarm.went is not None:
                del self.listed[name]
        return done

    def _event(self, name: str, what: str, t: float, user: str = "") -> None:
        self.history.appendleft({"name": name, "event": what, "t": t, "user": user})

    def view(self) -> dict[str, object]:
        alarms = [
            {"name": a.name, "state": a.state, "came": a.came, "went": a.went,
             "acked": a.acked, "acked_by": a.acked_by,
             "description": self.specs[a.name].description}
            for a in sorted(self.listed.values(), key=lambda a: -a.came)
        ]
        return {"alarms": alarms, "history": list(self.history)}

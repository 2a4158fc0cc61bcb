"""The HMI's alarm states (active/unacknowledged, active/acknowledged, cleared/unacknowledged)
from alarm tag values, with times and a bounded history. Pure: values and times are given."""

from __future__ import annotations

from plc_runtime.comm.web.alarms import HISTORY, AlarmLog, is_alarm_tag
from plc_runtime.image.iectypes import IecType
from plc_runtime.image.tagspec import TagSpec

SPECS = [TagSpec("alarm.a", IecType.BOOL, description="A"),
         TagSpec("alarm.b", IecType.BOOL), TagSpec("alarm.level", IecType.REAL),
         TagSpec("plc.fault", IecType.BOOL, system=True),
         TagSpec("task.main.watchdog", IecType.BOOL, system=True),
         TagSpec("spray.enable", IecType.BOOL)]


def states(log: AlarmLog) -> dict[str, str]:
    return {a["name"]: a["state"] for a in log.view()["alarms"]}  # type: ignore[index]


def test_which_tags_are_alarms() -> None:
    assert [s.name for s in SPECS if is_alarm_tag(s)] == [
        "alarm.a", "alarm.b", "plc.fault", "task.main.watchdog"]


def test_came_acknowledged_went() -> None:
    log = AlarmLog(SPECS)
    log.update({"alarm.a": False}, 1.0)
    assert states(log) == {}
    log.update({"alarm.a": True}, 2.0)
    assert states(log) == {"alarm.a": "active_unack"}
    assert log.acknowledge("op", 3.0) == ["alarm.a"]
    assert states(log) == {"alarm.a": "active_ack"}
    assert log.acknowledge("op", 3.5) == []  # nothing left to acknowledge
    log.update({"alarm.a": False}, 4.0)
    assert states(log) == {}
    assert [(e["event"], e["t"], e["user"]) for e in log.view()["history"]] == [  # type: ignore[index]
        ("went", 4.0, ""), ("acknowledged", 3.0, "op"), ("came", 2.0, "")]


def test_went_before_acknowledged_stays_until_acknowledged() -> None:
    log = AlarmLog(SPECS)
    log.update({"plc.fault": True}, 1.0)
    log.update({"plc.fault": False}, 2.0)
    assert states(log) == {"plc.fault": "cleared_unack"}
    view = log.view()["alarms"][0]  # type: ignore[index]
    assert (view["came"], view["went"], view["acked"]) == (1.0, 2.0, None)
    log.acknowledge("op", 3.0)
    assert states(log) == {}


def test_an_alarm_that_comes_again_is_a_new_unacknowledged_one() -> None:
    log = AlarmLog(SPECS)
    log.update({"alarm.b": True}, 1.0)
    log.acknowledge("op", 2.0)
    log.update({"alarm.b": False}, 3.0)
    log.update({"alarm.b": True}, 4.0)
    assert states(log) == {"alarm.b": "active_unack"}
    assert log.view()["alarms"][0]["came"] == 4.0  # type: ignore[index]


def test_history_keeps_the_last_1000_events() -> None:
    log = AlarmLog(SPECS)
    for i in range(HISTORY):  # 2 events each
        log.update({"alarm.a": i % 2 == 0, "alarm.b": i % 2 == 0}, float(i))
    history = log.view()["history"]
    assert len(history) == HISTORY  # type: ignore[arg-type]
    assert history[0]["t"] == float(HISTORY - 1)  # type: ignore[index]
    assert history[-1]["t"] == float(HISTORY // 2)  # type: ignore[index]

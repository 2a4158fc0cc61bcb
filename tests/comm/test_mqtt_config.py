"""``comm.mqtt`` in the project file and ``run --mqtt-broker``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from plc_runtime.project.loader import ConfigError, loads, with_overrides

BASE = """
project: {name: robot7}
io: {driver: none}
tasks: [{name: main, interval_ms: 10}]
tags:
  - {name: a, type: REAL}
  - {name: b, type: REAL, access: readwrite}
"""


def load(mqtt: str = "") -> object:
    return loads(BASE + (f"comm:\n  mqtt: {mqtt}\n" if mqtt else ""), base_dir=Path("."))


def test_defaults_off_and_edge_node_is_the_project() -> None:
    cfg = loads(BASE, base_dir=Path("."))
    assert cfg.mqtt.enabled is False
    assert cfg.mqtt.edge_node_id == "robot7"
    assert cfg.mqtt.accept_commands is False


def test_settings_are_read() -> None:
    cfg = loads(BASE + """comm:
  mqtt:
    enabled: true
    broker: mqtt://127.0.0.1:18830
    group_id: farm
    edge_node_id: r1
    device_id: d
    publish_period_ms: 50
    deadband: {default: 0.1, a: 2}
    accept_commands: [b]
""", base_dir=Path("."))
    m = cfg.mqtt
    assert (m.enabled, m.host_port, m.group_id, m.edge_node_id, m.device_id) == (
        True, ("127.0.0.1", 18830), "farm", "r1", "d")
    assert (m.publish_period_ms, m.deadband, m.tag_deadband) == (50.0, 0.1, (("a", 2.0),))
    assert m.accept_commands == ("b",)


@pytest.mark.parametrize(
    ("mqtt", "message"),
    [
        ("{broker: 'tcp://127.0.0.1:1883'}", "not an MQTT broker URL"),
        ("{broker: 'mqtt://127.0.0.1'}", "not an MQTT broker URL"),
        ("{deadband: {nope: 1}}", "no tag 'nope'"),
        ("{accept_commands: [a]}", "not access: readwrite"),
        ("{accept_commands: [zz]}", "no tag 'zz'"),
        ("{group_id: 'a/b'}", "group_id"),
        ("{password: secret}", "password"),
    ],
)
def test_bad_settings_are_refused(mqtt: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load(mqtt)
    assert message in str(err.value)


def test_broker_override_turns_the_node_on() -> None:
    cfg = with_overrides(loads(BASE, base_dir=Path(".")), mqtt_broker="mqtt://127.0.0.1:1999")
    assert cfg.mqtt.enabled and cfg.mqtt.host_port == ("127.0.0.1", 1999)
    with pytest.raises(ValueError, match="not an MQTT broker URL"):
        with_overrides(cfg, mqtt_broker="127.0.0.1:1999")


def test_run_refuses_a_bad_broker_url(tmp_path: Path) -> None:
    (tmp_path / "p.yaml").write_text(BASE)
    proc = subprocess.run(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", str(tmp_path / "p.yaml"),
         "--mqtt-broker", "http://x", "--duration", "1"],
        capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2 and "not an MQTT broker URL" in proc.stderr

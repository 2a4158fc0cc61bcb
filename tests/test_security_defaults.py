"""Security defaults: loopback unless configured, hashes only, read-only anonymous OPC UA."""

from __future__ import annotations

import urllib.parse
from pathlib import Path

import pytest

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import ConfigError, load, loads
from tests.runtime.support import RunningRuntime, project_without_opcua

REPO = Path(__file__).resolve().parent.parent
MINIMAL = "tasks:\n  - {name: main, interval_ms: 10}\ntags: []\n"


def test_defaults_listen_on_loopback_only() -> None:
    cfg = loads(MINIMAL)
    assert cfg.modbus.host == "127.0.0.1" and not cfg.modbus.read_only
    assert urllib.parse.urlparse(cfg.opcua.endpoint).hostname == "127.0.0.1"
    assert cfg.opcua.anonymous == "read" and cfg.opcua.users == ()
    default = load(PROJECT_FILE)
    assert default.modbus.host == "127.0.0.1"
    assert urllib.parse.urlparse(default.opcua.endpoint).hostname == "127.0.0.1"


def test_plain_passwords_are_refused() -> None:
    text = MINIMAL + ("comm:\n  opcua:\n    users:\n"
                      "      - {name: ann, role: operator, password_hash: hunter2}\n")
    with pytest.raises(ConfigError, match="not a password hash"):
        loads(text)


def listening(port: int) -> list[str]:
    """Local addresses in LISTEN state on ``port`` (from /proc/net/tcp and tcp6)."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except FileNotFoundError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, hexport = local.split(":")
            if state == "0A" and int(hexport, 16) == port:
                out.append(addr)
    return out


@pytest.mark.slow
def test_running_server_binds_loopback(tmp_path: Path) -> None:
    rt = RunningRuntime(project_without_opcua(tmp_path), tmp_path / "data")
    try:
        rt.wait_ready()
        addrs = listening(rt.port)
        assert addrs == ["0100007F"], addrs  # 127.0.0.1, and nothing else
    finally:
        rt.stop()

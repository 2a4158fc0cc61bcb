"""Docker cannot run here, so check that the Dockerfile and the compose lab name real CLI
commands (their arguments parse), real config files and tags, and the project's ports."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import urllib.parse
from pathlib import Path

import pytest
import yaml

from plc_runtime.cli import build_parser
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import load

REPO = Path(__file__).resolve().parent.parent
DOCKERFILE = (REPO / "Dockerfile").read_text()
COMPOSE = yaml.safe_load((REPO / "docker-compose.yml").read_text())


def instructions(name: str) -> list[str]:
    text = DOCKERFILE.replace("\\\n", " ")
    return [m.group(1).strip() for m in re.finditer(rf"^{name}\s+(.*)$", text, re.M)]


def check_command(argv: list[str]) -> None:
    """A plc-runtime command line: it must parse, and the files and tags it names exist."""
    assert argv[0] == "plc-runtime", argv
    args = build_parser().parse_args(argv[1:])
    if hasattr(args, "config"):
        cfg = load(REPO / args.config)
        for name in getattr(args, "tags", []):
            assert cfg.tag(name).modbus is not None, name
    if getattr(args, "port", None) is not None:
        assert args.port == load(REPO / args.config).modbus.port


def test_dockerfile_commands_are_real() -> None:
    cmd = json.loads(instructions("CMD")[0])
    check_command(cmd)
    assert cmd[1] == "run" and cmd[cmd.index("--host") + 1] == "0.0.0.0"
    health = instructions("HEALTHCHECK")[0]
    health_cmd = json.loads(health.split("CMD", 1)[1])
    check_command(health_cmd)
    assert health_cmd[1] == "health" and health_cmd[health_cmd.index("--host") + 1] == "127.0.0.1"


def test_dockerfile_basics() -> None:
    assert instructions("FROM")[0].startswith("python:3.11-slim")
    assert 'pip install -e ".[test]"' in DOCKERFILE  # the README's install
    user = instructions("USER")[-1]
    assert re.fullmatch(r"[1-9]\d*:[1-9]\d*", user)  # numeric and not root
    cfg = load(PROJECT_FILE)
    opcua_port = urllib.parse.urlparse(cfg.opcua.endpoint).port
    assert sorted(int(p) for p in instructions("EXPOSE")[0].split()) == sorted(
        [cfg.modbus.port, opcua_port])


def test_compose_lab() -> None:
    services = COMPOSE["services"]
    assert {"plc1", "plc2", "poller"} <= set(services)
    cfg = load(PROJECT_FILE)
    opcua_port = urllib.parse.urlparse(cfg.opcua.endpoint).port
    host_ports = []
    for name, svc in services.items():
        check_command(svc["command"])
        for mapping in svc.get("ports", []):
            host_ip, host_port, container_port = mapping.split(":")
            assert host_ip == "127.0.0.1"  # the lab publishes on the host's loopback only
            assert int(container_port) in (cfg.modbus.port, opcua_port), (name, mapping)
            host_ports.append(int(host_port))
    assert len(host_ports) == len(set(host_ports))
    poll = services["poller"]["command"]
    assert poll[1] == "read" and poll[poll.index("--host") + 1] == "plc1"
    assert services["poller"]["depends_on"]["plc1"]["condition"] == "service_healthy"


HADOLINT = shutil.which("hadolint") or shutil.which("hadolint", path=str(Path(sys.executable).parent))


@pytest.mark.skipif(HADOLINT is None, reason="hadolint not installed (the test extra has it)")
def test_hadolint_clean() -> None:
    assert HADOLINT is not None
    proc = subprocess.run([HADOLINT, str(REPO / "Dockerfile")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_dockerfile_python_modules_exist() -> None:
    import importlib.util

    modules = [m.group(1) for r in instructions("RUN") for m in re.finditer(r"python -m (\S+)", r)]
    assert "plc_runtime.comm.opcua.aspace" in modules  # the address-space cache is prebuilt
    for mod in modules:
        assert importlib.util.find_spec(mod) is not None, mod

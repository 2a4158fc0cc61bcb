"""Start a real `plc-runtime run` in a subprocess on free loopback ports, and stop it."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from plc_runtime.default_project import PROJECT_FILE, portable_text

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def project_without_opcua(tmp: Path, text: str | None = None) -> Path:
    text = text if text is not None else portable_text(PROJECT_FILE)
    assert "  opcua:\n" in text
    p = tmp / "project.yaml"
    p.write_text(text.replace("  opcua:\n", "  opcua:\n    enabled: false\n", 1))
    return p


def wait_for(pred: Callable[[], bool], timeout: float = 20.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


class RunningRuntime:
    """`plc-runtime run` in a subprocess; collects its log lines."""

    def __init__(self, config: Path, data_dir: Path, *extra: str) -> None:
        self.config = config
        self.port = free_port()
        self.opcua_port = free_port()
        self.lines: list[str] = []
        cmd = [sys.executable, "-m", "plc_runtime.cli", "run", "--config", str(config),
               "--data-dir", str(data_dir), "--modbus-port", str(self.port),
               "--opcua-port", str(self.opcua_port), "--web-port", "0", *extra]
        # its own session, so a test can end the whole runtime (and only it) with killpg
        self.proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                     text=True, cwd=REPO, start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))

    def log(self) -> str:
        return "\n".join(self.lines)

    def wait_ready(self, timeout: float = 30.0) -> None:
        wait_for(lambda: "in 2 processes, ready in" in self.log() or self.proc.poll() is not None,
                 timeout, "the runtime to start")
        assert self.proc.poll() is None, self.log()

    def pid_of(self, role: str, nth: int = -1) -> int:
        pids = [int(m) for m in re.findall(rf"{role} process (\d+) ready", self.log())]
        return pids[nth]

    def count(self, text: str) -> int:
        return self.log().count(text)

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._reader.join(5)
        return int(self.proc.returncode)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is gone for our purposes
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes of process group ``pgid``, from /proc."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            # the fields after the command name, which is in parentheses and may hold spaces
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        if fields[0] != "Z" and int(fields[2]) == pgid:
            out.append(int(entry.name))
    return out


def wait_group_gone(pgid: int, timeout: float = 20.0) -> None:
    """Wait until every process of the group has died: a SIGKILLed engine finishes the system
    call it is in (a retain file's rename, say) before it goes, after its parent is reaped."""
    wait_for(lambda: not group_members(pgid), timeout, f"process group {pgid} gone")

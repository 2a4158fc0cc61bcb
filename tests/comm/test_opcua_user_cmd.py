"""`plc-runtime user add`: the hash lands in comm.opcua.users, the rest of the file stays."""

from __future__ import annotations

import difflib
import io
import shutil
from pathlib import Path

import pytest

from plc_runtime.cli import main
from plc_runtime.comm.passwords import verify_password
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import load

ROOT = Path(__file__).resolve().parents[2]


def add(
    path: Path, name: str, role: str, password: str, monkeypatch: pytest.MonkeyPatch, *extra: str
) -> int:
    monkeypatch.setattr("sys.stdin", io.StringIO(password + "\n"))
    return main(["user", "add", name, "--role", role, "-c", str(path), "--password-stdin", *extra])


def only_insertions(before: str, after: str) -> list[str]:
    """The lines added; fails if any line of ``before`` was changed or removed."""
    added = []
    for line in difflib.ndiff(before.splitlines(), after.splitlines()):
        assert not line.startswith("- "), f"line changed or removed: {line!r}"
        if line.startswith("+ "):
            added.append(line[2:])
    return added


@pytest.fixture
def project(tmp_path: Path) -> Path:
    path = tmp_path / "hmi_tags.yaml"
    shutil.copy(PROJECT_FILE, path)
    shutil.copytree(PROJECT_FILE.parent / "programs", tmp_path / "programs")
    return path


def test_add_user_to_the_default_project(
    project: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    before = project.read_text()
    assert add(project, "alice", "operator", "alice-password", monkeypatch) == 0
    assert "added user 'alice' (operator)" in capsys.readouterr().out
    after = project.read_text()
    added = only_insertions(before, after)
    assert added[0].strip() == "users:" and "- name: alice" in added[1]
    (user,) = load(project).opcua.users
    assert (user.name, user.role) == ("alice", "operator")
    assert user.password_hash.startswith("scrypt$")
    assert verify_password("alice-password", user.password_hash)
    assert "alice-password" not in after


def test_second_user_and_replace(project: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert add(project, "alice", "operator", "alice-password", monkeypatch) == 0
    assert (
        add(project, "bob", "viewer", "bob-password", monkeypatch, "--scheme", "pbkdf2_sha256") == 0
    )
    middle = project.read_text()
    assert add(project, "bob", "engineer", "other-password", monkeypatch) == 2  # exists
    assert project.read_text() == middle
    assert add(project, "bob", "engineer", "other-password", monkeypatch, "--replace") == 0
    users = {u.name: u for u in load(project).opcua.users}
    assert users["alice"].role == "operator"
    assert users["bob"].role == "engineer"
    assert verify_password("other-password", users["bob"].password_hash)
    assert verify_password("alice-password", users["alice"].password_hash)


@pytest.mark.parametrize(
    "text",
    [
        "tasks: [{name: main, interval_ms: 10}]\ntags: []\n",
        "tasks: [{name: main, interval_ms: 10}]\ntags: []\ncomm:\n  modbus:\n    port: 5021\n",
        "tasks: [{name: main, interval_ms: 10}]\ncomm:\n  opcua:\n    anonymous: read  # c\n"
        "tags: []\n",
        "tasks: [{name: main, interval_ms: 10}]\ntags: []\ncomm:\n  opcua:\n    users: []  # none\n"
        "    anonymous: off\n",
        "tasks: [{name: main, interval_ms: 10}]\ntags: []\ncomm:\n  opcua:\n    users:\n"
        "    - name: old\n      role: viewer\n      password_hash: 'pbkdf2_sha256$1$AAAA$AAAA'\n",
    ],
)
def test_add_to_other_layouts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, text: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    assert add(path, "carl", "viewer", "carl-password", monkeypatch) == 0
    new = path.read_text()
    if "users: []" not in text:
        only_insertions(text, new)
    cfg = load(path)
    carl = [u for u in cfg.opcua.users if u.name == "carl"]
    assert len(carl) == 1 and verify_password("carl-password", carl[0].password_hash)
    if "anonymous: off" in text:
        assert cfg.opcua.anonymous == "off"


@pytest.mark.parametrize(
    ("text", "name", "password", "message"),
    [
        ("tasks: [{name: main, interval_ms: 10}]\ntags: []\n", "carl", "short", "at least 8"),
        (
            "tasks: [{name: main, interval_ms: 10}]\ntags: []\n",
            "9carl",
            "carl-password",
            "not a valid user name",
        ),
        (
            "tasks: [{name: main, interval_ms: 0.01}]\ntags: []\n",
            "carl",
            "carl-password",
            "has errors",
        ),
        (
            "tasks: [{name: main, interval_ms: 10}]\ntags: []\ncomm: {opcua: {anonymous: read}}\n",
            "carl",
            "carl-password",
            "flow style",
        ),
    ],
)
def test_refusals_leave_the_file_alone(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    text: str,
    name: str,
    password: str,
    message: str,
) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    assert add(path, name, "viewer", password, monkeypatch) == 2
    assert message in capsys.readouterr().err
    assert path.read_text() == text

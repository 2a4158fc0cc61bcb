"""plc-runtime user add NAME --role ROLE: put an OPC UA login into the project file.

The password is read from the terminal (asked twice), or from stdin when stdin is not a
terminal or ``--password-stdin`` is given (first line, newline stripped). Only a salted hash
goes into ``comm.opcua.users``. The file is edited as text, so its comments, order and
formatting stay as they were; the edited text is loaded and validated before it replaces the
file (atomically), and nothing is written if anything is wrong.
"""

from __future__ import annotations

import argparse
import getpass
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

from ..comm.passwords import MIN_PASSWORD_LENGTH, SCHEMES, hash_password
from ..project.loader import ConfigError, loads
from ..project.schema import IDENT_PATTERN, ROLES
from .core import add_config_arg


class UserEditError(ValueError):
    """The project file cannot be edited safely; the message says what to do instead."""


def register(sub: Any) -> None:
    p = sub.add_parser("user", help="manage OPC UA user logins in the project file")
    usub = p.add_subparsers(dest="user_command", required=True, metavar="ACTION")
    a = usub.add_parser("add", help="add a user (or change one with --replace)")
    a.add_argument("name", help="login name (letters, digits, _)")
    a.add_argument("--role", required=True, choices=ROLES, help="viewer, operator or engineer")
    add_config_arg(a, fallback=False)
    a.add_argument(
        "--password-stdin", action="store_true", help="read the password from stdin (first line)"
    )
    a.add_argument("--scheme", choices=SCHEMES, default="scrypt", help="hash (default scrypt)")
    a.add_argument(
        "--replace", action="store_true", help="change the role and password of an existing user"
    )
    a.set_defaults(func=cmd_user_add)


def _read_password(from_stdin: bool) -> str:
    if from_stdin or not sys.stdin.isatty():
        line = sys.stdin.readline()
        return line.rstrip("\r\n")
    first = getpass.getpass("Password: ")
    second = getpass.getpass("Repeat password: ")
    if first != second:
        raise UserEditError("the two passwords differ; nothing was changed")
    return first


def cmd_user_add(args: argparse.Namespace) -> int:
    path = Path(args.config)
    try:
        if not re.match(IDENT_PATTERN, args.name):
            raise UserEditError(
                f"'{args.name}' is not a valid user name: use letters, digits and '_', "
                "starting with a letter"
            )
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise UserEditError(f"cannot read {path}: {exc.strerror}") from None
        _validate(text, str(path), path)  # refuse to edit a file that is already broken
        password = _read_password(args.password_stdin)
        if len(password) < MIN_PASSWORD_LENGTH:
            raise UserEditError(f"the password must have at least {MIN_PASSWORD_LENGTH} characters")
        encoded = hash_password(password, args.scheme)
        new_text = add_user_text(text, args.name, args.role, encoded, replace=args.replace)
        cfg = _validate(new_text, str(path), path)
        if not any(
            u.name == args.name and u.password_hash == encoded and u.role == args.role
            for u in cfg.opcua.users
        ):  # pragma: no cover - a bug in the text edit, caught before writing
            raise UserEditError("the edited file does not hold the new user; nothing was written")
        _write_atomic(path, new_text)
    except UserEditError as exc:
        print(f"plc-runtime user add: {exc}", file=sys.stderr)
        return 2
    verb = "changed" if args.replace else "added"
    print(f"{verb} user '{args.name}' ({args.role}) in {path}; restart the runtime to apply")
    return 0


def _validate(text: str, filename: str, path: Path) -> Any:
    try:
        return loads(text, filename=filename, base_dir=path.resolve().parent)
    except ConfigError as exc:
        lines = "\n".join(str(i) for i in exc.issues)
        raise UserEditError(f"the project file has errors; fix them first:\n{lines}") from None


def _write_atomic(path: Path, text: str) -> None:
    mode = path.stat().st_mode & 0o777
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.resolve().parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path.resolve())  # a symlinked project file stays a link
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# --- the text edit ---------------------------------------------------------------------


def _q(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _user_lines(indent: int, name: str, role: str, encoded: str) -> list[str]:
    pad = " " * indent
    return [
        f"{pad}- name: {name}",
        f"{pad}  role: {role}",
        f"{pad}  password_hash: {_q(encoded)}",
    ]


def _get(node: yaml.Node, key: str) -> tuple[yaml.Node, yaml.Node] | None:
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode) and k.value == key:
                return k, v
    return None


def _insert_at(text: str, node: yaml.Node) -> int:
    """Where to insert lines that follow the block collection ``node`` (index of a line start)."""
    end = node.end_mark
    if end.index >= len(text):
        return len(text)
    line_start = end.index - end.column
    if text[line_start : end.index].strip() == "":
        return line_start  # the collection ended before the next token on this line
    nl = text.find("\n", end.index)
    return len(text) if nl < 0 else nl + 1


def _block(node: yaml.Node, what: str) -> None:
    if getattr(node, "flow_style", False):
        raise UserEditError(
            f"'{what}' is written in flow style ({{...}} or [...]); write it as a block "
            "mapping/list, or add the user by hand"
        )


def _splice(text: str, at: int, lines: list[str]) -> str:
    if at == len(text) and text and not text.endswith("\n"):
        text += "\n"
        at += 1
    return text[:at] + "".join(line + "\n" for line in lines) + text[at:]


def add_user_text(text: str, name: str, role: str, encoded: str, *, replace: bool = False) -> str:
    """``text`` with the user added to ``comm.opcua.users`` (or changed, with ``replace``)."""
    root = yaml.compose(text, Loader=yaml.SafeLoader)
    if not isinstance(root, yaml.MappingNode):
        raise UserEditError("the project file is not a mapping")
    _block(root, "(top level)")
    comm = _get(root, "comm")
    if comm is None:
        return _splice(
            text,
            len(text),
            ["comm:", "  opcua:", "    users:", *_user_lines(6, name, role, encoded)],
        )
    _, comm_node = comm
    if not isinstance(comm_node, yaml.MappingNode) or not comm_node.value:
        raise UserEditError("'comm' is not a non-empty mapping; add the user by hand")
    _block(comm_node, "comm")
    opcua = _get(comm_node, "opcua")
    if opcua is None:
        ind = comm_node.value[0][0].start_mark.column
        lines = [" " * ind + "opcua:", " " * (ind + 2) + "users:"]
        lines += _user_lines(ind + 4, name, role, encoded)
        return _splice(text, _insert_at(text, comm_node), lines)
    _, opcua_node = opcua
    if not isinstance(opcua_node, yaml.MappingNode) or not opcua_node.value:
        raise UserEditError("'comm.opcua' is not a non-empty mapping; add the user by hand")
    _block(opcua_node, "comm.opcua")
    users = _get(opcua_node, "users")
    ind = opcua_node.value[0][0].start_mark.column
    if users is None:
        lines = [" " * ind + "users:", *_user_lines(ind + 2, name, role, encoded)]
        return _splice(text, _insert_at(text, opcua_node), lines)
    users_key, users_node = users
    if not isinstance(users_node, yaml.SequenceNode):
        raise UserEditError("'comm.opcua.users' is not a list; add the user by hand")
    for item in users_node.value:
        found = _get(item, "name")
        if found is not None and found[1].value == name:
            if not replace:
                raise UserEditError(
                    f"user '{name}' already exists; use --replace to change its role and password"
                )
            return _replace_user(text, item, name, role, encoded)
    if replace:
        raise UserEditError(f"there is no user '{name}' to replace")
    if not users_node.value:  # `users: []`: becomes a block list
        block = "users:\n" + "\n".join(_user_lines(ind + 2, name, role, encoded))
        rest = text[users_node.end_mark.index :]
        rest = rest[1:] if rest.startswith("\n") else rest.lstrip(" ")
        return text[: users_key.start_mark.index] + block + "\n" + rest
    _block(users_node, "comm.opcua.users")
    dash = users_node.start_mark.column
    return _splice(text, _insert_at(text, users_node), _user_lines(dash, name, role, encoded))


def _replace_user(text: str, item: yaml.Node, name: str, role: str, encoded: str) -> str:
    edits: list[tuple[int, int, str]] = []
    for key, value in (("role", role), ("password_hash", _q(encoded))):
        found = _get(item, key)
        if found is None or not isinstance(found[1], yaml.ScalarNode):
            raise UserEditError(f"user '{name}' has no '{key}' to replace; edit it by hand")
        node = found[1]
        edits.append((node.start_mark.index, node.end_mark.index, value))
    for start, end, value in sorted(edits, reverse=True):
        text = text[:start] + value + text[end:]
    return text

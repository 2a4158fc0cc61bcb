"""Password hashes, the user manager and the permission rules (no network)."""

from __future__ import annotations

import base64
import hashlib

import pytest
from asyncua import ua
from asyncua.crypto.permission_rules import UserRole

from plc_runtime.comm.opcua.access import (
    ROLE_RIGHTS,
    PlcPermissions,
    PlcUserManager,
    rights_of,
)
from plc_runtime.comm.passwords import (
    PasswordHashError,
    check_hash,
    hash_password,
    verify_password,
)
from plc_runtime.project.loader import UserSpec, loads


def _unb64(s: str) -> bytes:
    return base64.b64decode(s + "=" * (-len(s) % 4))


def test_scrypt_hash_is_what_hashlib_computes() -> None:
    encoded = hash_password("correct horse", n=2**10, r=8, p=1)
    scheme, n, r, p, salt, digest = encoded.split("$")
    assert (scheme, n, r, p) == ("scrypt", "1024", "8", "1")
    want = hashlib.scrypt(b"correct horse", salt=_unb64(salt), n=1024, r=8, p=1, dklen=32)
    assert _unb64(digest) == want
    assert verify_password("correct horse", encoded)
    assert not verify_password("correct horsf", encoded)


def test_pbkdf2_hash_is_what_hashlib_computes() -> None:
    encoded = hash_password("correct horse", "pbkdf2_sha256", iterations=1000)
    scheme, iterations, salt, digest = encoded.split("$")
    assert (scheme, iterations) == ("pbkdf2_sha256", "1000")
    want = hashlib.pbkdf2_hmac("sha256", b"correct horse", _unb64(salt), 1000, 32)
    assert _unb64(digest) == want
    assert verify_password("correct horse", encoded)
    assert not verify_password("", encoded)


def test_every_hash_has_its_own_salt() -> None:
    a, b = (hash_password("same password", n=2**10) for _ in range(2))
    assert a != b and a.split("$")[4] != b.split("$")[4]


@pytest.mark.parametrize(
    "bad",
    [
        "",
        "plain",
        "scrypt$1000$8$1$AAAA$AAAA",
        "scrypt$1024$8$1$AAAA",
        "md5$x$y",
        "pbkdf2_sha256$0$AAAA$AAAA",
        "pbkdf2_sha256$10$!!$AAAA",
    ],
)
def test_malformed_hashes_are_refused(bad: str) -> None:
    with pytest.raises(PasswordHashError, match="plc-runtime user add"):
        check_hash(bad)
    with pytest.raises(PasswordHashError):
        verify_password("x", bad)


def test_empty_password_cannot_be_hashed() -> None:
    with pytest.raises(ValueError, match="empty"):
        hash_password("")


def test_config_accepts_hashes_and_refuses_plain_passwords() -> None:
    encoded = hash_password("a-good-password", n=2**10)
    base = "tasks: [{name: main, interval_ms: 10}]\ntags: []\ncomm:\n  opcua:\n    users:\n"
    cfg = loads(base + f'      - {{name: ann, role: viewer, password_hash: "{encoded}"}}\n')
    assert cfg.opcua.users == (UserSpec("ann", "viewer", encoded),)
    with pytest.raises(ValueError, match="plain passwords are never stored"):
        loads(base + "      - {name: ann, role: viewer, password_hash: secret}\n")


# --- the user manager ---------------------------------------------------------------------

USERS = [
    UserSpec("vera", "viewer", hash_password("vera-pass-1", n=2**10)),
    UserSpec("otto", "operator", hash_password("otto-pass-1", "pbkdf2_sha256", iterations=1000)),
    UserSpec("erik", "engineer", hash_password("erik-pass-1", n=2**10)),
]


@pytest.mark.parametrize(
    ("name", "password", "role"),
    [
        ("vera", "vera-pass-1", "viewer"),
        ("otto", "otto-pass-1", "operator"),
        ("erik", "erik-pass-1", "engineer"),
    ],
)
def test_good_logins_get_their_role(name: str, password: str, role: str) -> None:
    user = PlcUserManager(USERS, "read").get_user(None, name, password)
    assert user is not None and user.name == name
    assert user.role == UserRole.User  # never asyncua's Admin
    assert rights_of(user) == ROLE_RIGHTS[role]


@pytest.mark.parametrize(
    ("name", "password"),
    [("vera", "otto-pass-1"), ("otto", ""), ("nobody", "x"), ("admin", "admin"), ("Admin", "")],
)
def test_bad_logins_are_refused(name: str, password: str) -> None:
    assert PlcUserManager(USERS, "read").get_user(None, name, password) is None


def test_anonymous_is_a_viewer_or_nobody() -> None:
    anon = PlcUserManager(USERS, "read").get_user(None)
    assert anon is not None and anon.role == UserRole.Anonymous
    assert rights_of(anon) == ROLE_RIGHTS["viewer"]
    assert PlcUserManager(USERS, "off").get_user(None) is None


def test_roles_nest() -> None:
    assert ROLE_RIGHTS["viewer"] < ROLE_RIGHTS["operator"] < ROLE_RIGHTS["engineer"]


def test_permission_rules_allow_services_but_not_node_management() -> None:
    rules = PlcPermissions()
    anon = PlcUserManager(USERS, "read").get_user(None)
    for allowed in (
        "ReadRequest",
        "WriteRequest",
        "CallRequest",
        "HistoryReadRequest",
        "CreateMonitoredItemsRequest",
        "BrowseRequest",
    ):
        nid = ua.NodeId(getattr(ua.ObjectIds, f"{allowed}_Encoding_DefaultBinary"))
        assert rules.check_validity(anon, nid, None)
    for refused in (
        "AddNodesRequest",
        "DeleteNodesRequest",
        "AddReferencesRequest",
        "DeleteReferencesRequest",
        "HistoryUpdateRequest",
    ):
        nid = ua.NodeId(getattr(ua.ObjectIds, f"{refused}_Encoding_DefaultBinary"))
        assert not rules.check_validity(anon, nid, None)

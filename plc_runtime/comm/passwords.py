"""Salted password hashes for OPC UA user logins (hashlib only, no I/O).

Two formats, both self-describing so that the cost parameters travel with the hash:

* ``scrypt$N$r$p$SALT$HASH`` (the default): ``hashlib.scrypt`` with cost ``N`` (a power of
  two), block size ``r`` and parallelism ``p``;
* ``pbkdf2_sha256$ITERATIONS$SALT$HASH``: ``hashlib.pbkdf2_hmac('sha256', ...)``.

SALT and HASH are standard base64 without padding. Verification is constant-time
(``hmac.compare_digest``). A login blocks the OPC UA event loop while the hash is computed
(about 50 ms for the scrypt default), which is why the defaults are moderate.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import os

__all__ = [
    "MIN_PASSWORD_LENGTH",
    "SCHEMES",
    "PasswordHashError",
    "check_hash",
    "hash_password",
    "verify_password",
]

SCHEMES = ("scrypt", "pbkdf2_sha256")
MIN_PASSWORD_LENGTH = 8

SCRYPT_N = 2**14  # 16 MiB with r = 8
SCRYPT_R = 8
SCRYPT_P = 1
PBKDF2_ITERATIONS = 600_000  # OWASP 2023 figure for PBKDF2-HMAC-SHA256
_DKLEN = 32
_SALT_BYTES = 16


class PasswordHashError(ValueError):
    """A stored hash that is not in one of the formats above."""


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii").rstrip("=")


def _unb64(text: str) -> bytes:
    return base64.b64decode(text + "=" * (-len(text) % 4), validate=True)


def _scrypt(password: bytes, salt: bytes, n: int, r: int, p: int, dklen: int) -> bytes:
    # maxmem must cover 128 * n * r bytes (plus slack) or OpenSSL refuses
    return hashlib.scrypt(
        password, salt=salt, n=n, r=r, p=p, maxmem=129 * n * r * p + 2**20, dklen=dklen
    )


def hash_password(
    password: str,
    scheme: str = "scrypt",
    *,
    salt: bytes | None = None,
    n: int = SCRYPT_N,
    r: int = SCRYPT_R,
    p: int = SCRYPT_P,
    iterations: int = PBKDF2_ITERATIONS,
) -> str:
    """The stored form of ``password`` (a fresh random salt unless one is given)."""
    if not password:
        raise ValueError("the password is empty")
    salt = os.urandom(_SALT_BYTES) if salt is None else salt
    pw = password.encode("utf-8")
    if scheme == "scrypt":
        if n < 2 or n & (n - 1):
            raise ValueError(f"scrypt N must be a power of two > 1, not {n}")
        digest = _scrypt(pw, salt, n, r, p, _DKLEN)
        return f"scrypt${n}${r}${p}${_b64(salt)}${_b64(digest)}"
    if scheme == "pbkdf2_sha256":
        if iterations < 1:
            raise ValueError("pbkdf2 iterations must be >= 1")
        digest = hashlib.pbkdf2_hmac("sha256", pw, salt, iterations, _DKLEN)
        return f"pbkdf2_sha256${iterations}${_b64(salt)}${_b64(digest)}"
    raise ValueError(f"unknown password scheme '{scheme}'; use one of {', '.join(SCHEMES)}")


def _parse(encoded: str) -> tuple[str, tuple[int, ...], bytes, bytes]:
    parts = encoded.split("$")
    try:
        if parts[0] == "scrypt" and len(parts) == 6:
            n, r, p = (int(x) for x in parts[1:4])
            if n < 2 or n & (n - 1) or r < 1 or p < 1:
                raise ValueError
            return "scrypt", (n, r, p), _unb64(parts[4]), _unb64(parts[5])
        if parts[0] == "pbkdf2_sha256" and len(parts) == 4:
            iterations = int(parts[1])
            if iterations < 1:
                raise ValueError
            return "pbkdf2_sha256", (iterations,), _unb64(parts[2]), _unb64(parts[3])
    except ValueError:
        pass
    raise PasswordHashError(
        "not a password hash of the form scrypt$N$r$p$SALT$HASH or "
        "pbkdf2_sha256$ITERATIONS$SALT$HASH; make one with `plc-runtime user add`"
    )


def check_hash(encoded: str) -> None:
    """Raise PasswordHashError if ``encoded`` is not a well-formed stored hash."""
    _parse(encoded)


def verify_password(password: str, encoded: str) -> bool:
    """True if ``password`` matches the stored hash (PasswordHashError if it is malformed)."""
    scheme, params, salt, expected = _parse(encoded)
    pw = password.encode("utf-8")
    if scheme == "scrypt":
        n, r, p = params
        got = _scrypt(pw, salt, n, r, p, len(expected))
    else:
        got = hashlib.pbkdf2_hmac("sha256", pw, salt, params[0], len(expected))
    return hmac.compare_digest(got, expected)

"""Which client certificates the OPC UA server trusts (``comm.opcua.trusted_clients``).

Without the setting, a client's application certificate is accepted as long as it is
well-formed (asyncua's default): logins and roles still decide what a session may do. With
``trusted_clients: FOLDER``, a session on a secure endpoint needs a client certificate that
is in that folder (DER or PEM files, one certificate each; or a CA certificate there that
signed it), within its validity dates, made for a client (ExtendedKeyUsage clientAuth),
and whose SubjectAltName URI is the ApplicationUri the client announces. Anything else is
refused at CreateSession with BadCertificateUntrusted (or the matching Bad code), and the
log says whose certificate it was. The folder is read at start; restart to apply changes.
Sessions on the None endpoint carry no certificate and are not affected.

asyncua logs each refusal as a traceback at ERROR; the server logs its own one line instead.
Only the records asyncua logs inside this server's own checks are dropped, and only while
the server runs (``quiet_validator_logs``): other asyncua users in the process keep theirs.
"""

from __future__ import annotations

import contextlib
import contextvars
import logging
import threading
from collections.abc import Awaitable, Callable, Iterator
from pathlib import Path

from asyncua import ua
from asyncua.crypto.truststore import TrustStore
from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions
from cryptography import x509

from . import compat
from .security import OpcuaSecurityError

__all__ = ["CERT_SUFFIXES", "quiet_validator_logs", "trusted_client_validator"]

log = logging.getLogger("plc_runtime.comm.opcua")

CERT_SUFFIXES = (".der", ".pem")  # the files asyncua's TrustStore reads
Validator = Callable[[x509.Certificate, ua.ApplicationDescription], Awaitable[None]]
VALIDATOR_LOGGERS = compat.VALIDATOR_LOGGERS

_in_our_check = contextvars.ContextVar("plc_runtime_opcua_trust_check", default=False)


class _OurChecks(logging.Filter):
    """Drops what asyncua logs while one of our validators runs (we log the refusal)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not _in_our_check.get()


_FILTER = _OurChecks()
_filter_lock = threading.Lock()
_filter_users = 0


@contextlib.contextmanager
def quiet_validator_logs() -> Iterator[None]:
    """While inside, asyncua's validator loggers drop the records of our own checks.

    Counted, so that several servers in one process can overlap."""
    global _filter_users
    with _filter_lock:
        if _filter_users == 0:
            for name in VALIDATOR_LOGGERS:
                logging.getLogger(name).addFilter(_FILTER)
        _filter_users += 1
    try:
        yield
    finally:
        with _filter_lock:
            _filter_users -= 1
            if _filter_users == 0:
                for name in VALIDATOR_LOGGERS:
                    logging.getLogger(name).removeFilter(_FILTER)


def _subject(cert: x509.Certificate) -> str:
    cn = cert.subject.get_attributes_for_oid(x509.NameOID.COMMON_NAME)
    return str(cn[0].value) if cn else cert.subject.rfc4514_string()


async def trusted_client_validator(folder: Path) -> tuple[Validator, int]:
    """The validator for a server and the number of certificates found in ``folder``.

    Raises ``OpcuaSecurityError`` if the folder is missing or holds a file that is not a
    certificate (a typo should not silently trust nobody or everybody)."""
    if not folder.is_dir():
        raise OpcuaSecurityError(
            f"comm.opcua.trusted_clients: {folder} is not a folder; create it and put the "
            "certificates of the clients to trust in it (DER or PEM)"
        )
    files = sorted(p for p in folder.iterdir() if p.is_file())
    bad = [p.name for p in files if p.suffix.lower() not in CERT_SUFFIXES]
    if bad:
        raise OpcuaSecurityError(
            f"comm.opcua.trusted_clients: {folder} holds files that are not certificates "
            f"({', '.join(bad)}); it may only hold {', '.join(CERT_SUFFIXES)} files"
        )
    for p in files:
        data = p.read_bytes()
        try:
            if b"-----BEGIN" in data:
                x509.load_pem_x509_certificate(data)
            else:
                x509.load_der_x509_certificate(data)
        except ValueError as exc:
            raise OpcuaSecurityError(
                f"comm.opcua.trusted_clients: {p} is not a readable certificate ({exc})"
            ) from None
    store = TrustStore([folder], [])
    await store.load()
    checker = CertificateValidator(
        CertificateValidatorOptions.TRUSTED_VALIDATION | CertificateValidatorOptions.PEER_CLIENT,
        store,
    )

    async def validate(cert: x509.Certificate, app: ua.ApplicationDescription) -> None:
        # asyncua's log of a refusal is a traceback at ERROR: ours below says it in one line
        token = _in_our_check.set(True)
        try:
            await checker.validate(cert, app)
        except compat.ServiceError as exc:
            name = ua.StatusCode(exc.code).name
            log.warning(
                "OPC UA: client certificate of %s (%s, %s) refused: %s; trusted are the "
                "certificates in %s",
                app.ApplicationUri,
                _subject(cert),
                app.ApplicationName.Text if app.ApplicationName else "?",
                name,
                folder,
            )
            raise
        finally:
            _in_our_check.reset(token)

    return validate, len(files)

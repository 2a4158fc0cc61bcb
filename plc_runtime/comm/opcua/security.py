"""Security of the OPC UA server: endpoints, and the application certificate they need.

``comm.opcua.security`` lists the endpoints: ``none`` (no signing, no encryption; the
default, meant for localhost) and ``basic256sha256_sign_encrypt``. A secure endpoint needs a
certificate and its private key: the configured ones (``certificate`` / ``private_key``),
or, when none are configured, a self-signed pair made at the first start in
``<data_dir>/opcua/`` (key file mode 0600) and reused afterwards so clients keep trusting it.

asyncua silently drops a secure endpoint it has no certificate for; here a missing,
unreadable, mismatched or expired certificate raises ``OpcuaSecurityError`` and the server
does not start.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import socket
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from asyncua import ua
from asyncua.crypto.cert_gen import generate_private_key, generate_self_signed_app_certificate
from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import rsa
from cryptography.x509.oid import ExtendedKeyUsageOID

from ...project.loader import OpcuaSettings

__all__ = [
    "CERT_DAYS",
    "POLICIES",
    "Credentials",
    "OpcuaSecurityError",
    "load_credentials",
]

log = logging.getLogger("plc_runtime.comm.opcua")

POLICIES: dict[str, ua.SecurityPolicyType] = {
    "none": ua.SecurityPolicyType.NoSecurity,
    "basic256sha256_sign_encrypt": ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt,
}
CERT_DAYS = 5 * 365
GENERATED_CERT = "server_cert.der"
GENERATED_KEY = "server_key.pem"


class OpcuaSecurityError(ValueError):
    """The security settings cannot be honoured; the message says what to fix."""


@dataclass(frozen=True)
class Credentials:
    certificate: x509.Certificate
    private_key: Any
    cert_path: Path
    key_path: Path
    application_uri: str
    generated: bool


def _read(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise OpcuaSecurityError(f"comm.opcua.{what}: cannot read {path}: {exc.strerror}") from None


def _load_cert(path: Path) -> x509.Certificate:
    data = _read(path, "certificate")
    try:
        if b"-----BEGIN" in data:
            return x509.load_pem_x509_certificate(data)
        return x509.load_der_x509_certificate(data)
    except ValueError as exc:
        raise OpcuaSecurityError(
            f"comm.opcua.certificate: {path} is not a PEM or DER X.509 certificate ({exc})"
        ) from None


def _load_key(path: Path) -> Any:
    data = _read(path, "private_key")
    try:
        if b"-----BEGIN" in data:
            return serialization.load_pem_private_key(data, password=None)
        return serialization.load_der_private_key(data, password=None)
    except TypeError:
        raise OpcuaSecurityError(
            f"comm.opcua.private_key: {path} is encrypted; give the key without a password "
            "(and protect the file instead, e.g. mode 0600)"
        ) from None
    except ValueError as exc:
        raise OpcuaSecurityError(
            f"comm.opcua.private_key: {path} is not a PEM or DER private key ({exc})"
        ) from None


def _san_uris(cert: x509.Certificate) -> list[str]:
    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName)
    except x509.ExtensionNotFound:
        return []
    return list(san.value.get_values_for_type(x509.UniformResourceIdentifier))


def check_pair(cert: x509.Certificate, key: Any, cert_path: Path) -> None:
    """Raise OpcuaSecurityError unless ``cert`` and ``key`` can serve Basic256Sha256."""
    if not isinstance(key, rsa.RSAPrivateKey):
        raise OpcuaSecurityError(
            f"comm.opcua.private_key: Basic256Sha256 needs an RSA key, not {type(key).__name__}"
        )
    if key.key_size < 2048:
        raise OpcuaSecurityError(
            f"comm.opcua.private_key: a {key.key_size}-bit RSA key is too short for "
            "Basic256Sha256; use 2048 to 4096 bits"
        )
    pub = cert.public_key()
    if (
        not isinstance(pub, rsa.RSAPublicKey)
        or pub.public_numbers() != key.public_key().public_numbers()
    ):
        raise OpcuaSecurityError(
            f"comm.opcua.certificate: {cert_path} does not belong to the private key "
            "(their public keys differ)"
        )
    now = datetime.now(UTC)
    if cert.not_valid_after_utc < now:
        raise OpcuaSecurityError(
            f"comm.opcua.certificate: {cert_path} expired on {cert.not_valid_after_utc:%Y-%m-%d}"
        )
    if cert.not_valid_before_utc > now:
        raise OpcuaSecurityError(
            f"comm.opcua.certificate: {cert_path} is not valid before "
            f"{cert.not_valid_before_utc:%Y-%m-%d}; check the clock"
        )


def _generate(folder: Path, app_uri: str, host: str, name: str) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    key = generate_private_key()
    alt: list[x509.GeneralName] = [
        x509.UniformResourceIdentifier(app_uri),
        x509.DNSName(socket.gethostname()),
        x509.DNSName("localhost"),
    ]
    try:
        alt.append(x509.IPAddress(ipaddress.ip_address(host)))
    except ValueError:
        if host not in ("localhost", socket.gethostname()):
            alt.append(x509.DNSName(host))
    cert = generate_self_signed_app_certificate(
        key,
        name,
        {"organizationName": "plc-runtime"},
        alt,
        extended=[ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH],
        days=CERT_DAYS,
    )
    key_path, cert_path = folder / GENERATED_KEY, folder / GENERATED_CERT
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(pem)
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.DER))
    log.info("OPC UA: made a self-signed certificate %s (valid %d days)", cert_path, CERT_DAYS)
    return cert_path, key_path


def load_credentials(
    settings: OpcuaSettings, data_dir: Path, app_uri: str, host: str, name: str
) -> Credentials | None:
    """The certificate and key the endpoints need, or None when no endpoint needs one.

    The application URI is the certificate's own (its SubjectAltName URI) when one is
    configured, since clients check that the two agree.
    """
    secure = any(s != "none" for s in settings.security)
    for s in settings.security:
        if s not in POLICIES:
            raise OpcuaSecurityError(
                f"comm.opcua.security: unknown mode '{s}'; use {', '.join(POLICIES)}"
            )
    if (settings.certificate is None) != (settings.private_key is None):
        raise OpcuaSecurityError(
            "comm.opcua: give both 'certificate' and 'private_key', or neither "
            "(then a self-signed pair is made in the data folder)"
        )
    if settings.certificate is not None and settings.private_key is not None:
        cert, key = _load_cert(settings.certificate), _load_key(settings.private_key)
        check_pair(cert, key, settings.certificate)
        uris = _san_uris(cert)
        if not uris:
            log.warning(
                "OPC UA: certificate %s has no SubjectAltName URI; most clients refuse that",
                settings.certificate,
            )
        return Credentials(
            cert,
            key,
            settings.certificate,
            settings.private_key,
            uris[0] if uris else app_uri,
            False,
        )
    if not secure:
        return None
    folder = data_dir / "opcua"
    cert_path, key_path = folder / GENERATED_CERT, folder / GENERATED_KEY
    if not (cert_path.exists() and key_path.exists()):
        try:
            _generate(folder, app_uri, host, name)
        except OSError as exc:
            raise OpcuaSecurityError(
                f"comm.opcua: cannot write a certificate into {folder}: {exc.strerror}; "
                "make the data folder writable or configure certificate and private_key"
            ) from None
    cert, key = _load_cert(cert_path), _load_key(key_path)
    try:
        check_pair(cert, key, cert_path)
        if app_uri not in _san_uris(cert):
            raise OpcuaSecurityError(f"{cert_path} was made for another application URI")
    except OpcuaSecurityError as exc:
        # our own certificate: make a new one, and say so (clients must trust it again)
        log.warning("OPC UA: %s; making a new self-signed certificate", exc)
        _generate(folder, app_uri, host, name)
        cert, key = _load_cert(cert_path), _load_key(key_path)
        check_pair(cert, key, cert_path)
    return Credentials(cert, key, cert_path, key_path, app_uri, True)

"""The web HMI over TLS (``comm.web.certificate`` / ``private_key``): a real HTTPS server on
127.0.0.1 with a certificate made here, and aiohttp's client trusting only that certificate."""

from __future__ import annotations

import dataclasses
import datetime
import ipaddress
import ssl
from pathlib import Path

import aiohttp
import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from tests.comm.web_support import PASSWORDS, RunningWeb, project


def make_certificate(folder: Path) -> tuple[Path, Path]:
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "plc-runtime test")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder().subject_name(name).issuer_name(name)
        .public_key(key.public_key()).serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=1))
        .add_extension(x509.SubjectAlternativeName(
            [x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]), critical=False)
        .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
        .sign(key, hashes.SHA256())
    )
    cert_path, key_path = folder / "web.crt", folder / "web.key"
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    key_path.write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                           serialization.PrivateFormat.PKCS8,
                                           serialization.NoEncryption()))
    return cert_path, key_path


async def test_https_with_the_configured_certificate_and_a_secure_cookie(tmp_path: Path) -> None:
    cert, key = make_certificate(tmp_path)
    cfg = project(tmp_path)
    cfg = dataclasses.replace(cfg, web=dataclasses.replace(cfg.web, certificate=cert,
                                                           private_key=key))
    rw = RunningWeb(cfg)
    rw.comm.start()
    try:
        rw.step(3)
        assert rw.server.url.startswith("https://127.0.0.1:")
        trust = ssl.create_default_context(cafile=str(cert))
        jar = aiohttp.CookieJar(unsafe=True)
        async with aiohttp.ClientSession(cookie_jar=jar) as s:
            base = f"https://127.0.0.1:{rw.server.port}"
            async with s.get(f"{base}/api/tags?names=plc.cycle_count", ssl=trust) as r:
                assert r.status == 200
                cycles = rw.engine.snapshot()["plc.cycle_count"]
                assert (await r.json()) == {"plc.cycle_count": cycles}
            async with s.post(f"{base}/api/login", ssl=trust,
                              json={"user": "operator", "password": PASSWORDS["operator"]}) as r:
                assert r.status == 200
                parts = [p.strip().lower() for p in r.headers["Set-Cookie"].split(";")]
                assert "secure" in parts and "httponly" in parts
            # a client that does not trust that certificate is refused by TLS itself
            with pytest.raises(aiohttp.ClientConnectorCertificateError):
                async with s.get(f"{base}/api/tags", ssl=ssl.create_default_context()):
                    pass
    finally:
        rw.close()

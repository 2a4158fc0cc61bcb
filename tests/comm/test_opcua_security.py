"""Endpoints, certificates and logins of the OPC UA server."""

from __future__ import annotations

import asyncio
import datetime as dt
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import rsa
from cryptography.x509.oid import NameOID

from plc_runtime.comm.opcua.security import OpcuaSecurityError
from plc_runtime.comm.opcua.server import OpcuaServer
from plc_runtime.comm.passwords import hash_password
from plc_runtime.project.loader import PlcConfig
from plc_runtime.scan.engine import ScanEngine
from tests.comm.opcua_client_worker import ClientError, ClientProcess
from tests.comm.opcua_support import RunningServer, project, running

SECURE = ["none", "basic256sha256_sign_encrypt"]
OTTO = ("otto", "operator", "otto-pass-1")


def secure_project(data_dir: Path, **more: object) -> PlcConfig:
    users = [(OTTO[0], OTTO[1], hash_password(OTTO[2], n=2**10))]
    more.setdefault("security", SECURE)
    return project(data_dir, users=users, **more)


@pytest.fixture(scope="module")
def client() -> Iterator[ClientProcess]:
    proc = ClientProcess()
    yield proc
    proc.close()


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("opcua-secure")


@pytest.fixture(scope="module")
def rs(data_dir: Path) -> Iterator[RunningServer]:
    with running(secure_project(data_dir)) as server:
        yield server


def test_both_endpoints_are_offered(rs: RunningServer, client: ClientProcess) -> None:
    eps = client.run("endpoints", rs.url)
    assert sorted((p, m) for p, m, _tokens in eps) == [
        ("Basic256Sha256", "SignAndEncrypt"),
        ("None", "None_"),
    ]
    assert all(tokens == ["Anonymous", "UserName"] for _p, _m, tokens in eps)


def test_certificate_is_made_in_the_data_folder(rs: RunningServer, data_dir: Path) -> None:
    cert_file = data_dir / "opcua" / "server_cert.der"
    key_file = data_dir / "opcua" / "server_key.pem"
    cert = x509.load_der_x509_certificate(cert_file.read_bytes())
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.UniformResourceIdentifier) == [rs.server.application_uri]
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    key = serialization.load_pem_private_key(key_file.read_bytes(), password=None)
    assert isinstance(key, rsa.RSAPrivateKey) and key.key_size >= 2048
    assert cert.public_key().public_numbers() == key.public_key().public_numbers()  # type: ignore[union-attr]


def test_secure_login_with_good_password_may_write(
    rs: RunningServer, client: ClientProcess, tmp_path: Path
) -> None:
    client.run("connect", rs.url, OTTO[0], OTTO[2], str(tmp_path / "client"))
    assert client.run("write", [("ns=2;s=t.real_rw", 4.0, "Float")]) == ["Good"]
    rs.step()
    assert client.run("read", "ns=2;s=t.real_rw")[:2] == (4.0, "Good")


def test_secure_login_with_bad_password_is_refused(
    rs: RunningServer, client: ClientProcess, tmp_path: Path
) -> None:
    with pytest.raises(ClientError) as err:
        client.run("connect", rs.url, OTTO[0], "not-the-password", str(tmp_path / "client"))
    assert err.value.status == "BadUserAccessDenied"


def test_repeated_bad_logins_lock_the_user_for_a_while(
    rs: RunningServer, client: ClientProcess, tmp_path: Path
) -> None:
    """Six bad passwords over real secure sessions: the right one is refused until the
    one-second lock has run out (the throttle's clock is a fake one the test moves)."""
    assert rs.server.server is not None
    throttle = rs.server.server.iserver.user_manager.throttle
    now = [5000.0]
    real_clock, throttle.clock = throttle.clock, lambda: now[0]
    throttle.succeeded(OTTO[0])  # no failures left over from the tests before
    try:
        for _ in range(6):
            with pytest.raises(ClientError) as err:
                client.run("connect", rs.url, OTTO[0], "guess", str(tmp_path / "client"))
            assert err.value.status == "BadUserAccessDenied"
        with pytest.raises(ClientError) as err:
            client.run("connect", rs.url, OTTO[0], OTTO[2], str(tmp_path / "client"))
        assert err.value.status == "BadUserAccessDenied"
        now[0] += 1.0
        client.run("connect", rs.url, OTTO[0], OTTO[2], str(tmp_path / "client"))
        assert client.run("read", "ns=2;s=t.real_rw")[1] == "Good"
        assert throttle.failures(OTTO[0]) == 0
    finally:
        throttle.clock = real_clock


def test_anonymous_may_read_but_not_write(
    rs: RunningServer, client: ClientProcess, tmp_path: Path
) -> None:
    client.run("connect", rs.url, None, None, str(tmp_path / "client"))
    assert client.run("read", "ns=2;s=t.real_rw")[1] == "Good"
    codes = client.run(
        "write", [("ns=2;s=t.real_rw", 1.0, "Float"), ("ns=2;s=t.bool_rw", True, "Boolean")]
    )
    assert codes == ["BadUserAccessDenied", "BadUserAccessDenied"]
    assert client.run(
        "call", "ns=2;s=/PLC/Programs/ctl/pid1", "ns=2;s=/PLC/Programs/ctl/pid1/StartPretuning", []
    )[0] == ("BadUserAccessDenied")


def test_certificate_is_reused_at_the_next_start(data_dir: Path, rs: RunningServer) -> None:
    before = (data_dir / "opcua" / "server_cert.der").read_bytes()
    server = OpcuaServer(secure_project(data_dir), ScanEngine(secure_project(data_dir)))
    from plc_runtime.comm.opcua.security import load_credentials

    creds = load_credentials(server.settings, data_dir, server.application_uri, "127.0.0.1", "test")
    assert creds is not None and creds.generated
    assert (data_dir / "opcua" / "server_cert.der").read_bytes() == before


# --- start refused ------------------------------------------------------------------------


def _start(cfg: PlcConfig) -> None:
    server = OpcuaServer(cfg, ScanEngine(cfg, retain=False))

    async def go() -> None:
        try:
            await server.start()
        finally:
            await server.stop()

    asyncio.run(go())


def _self_signed(
    folder: Path, *, days: int = 30, past: bool = False, bits: int = 2048
) -> tuple[Path, Path]:
    key = rsa.generate_private_key(public_exponent=65537, key_size=bits)
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "t")])
    now = dt.datetime.now(dt.UTC)
    start = now - dt.timedelta(days=2 * days) if past else now - dt.timedelta(days=1)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(start + dt.timedelta(days=days))
        .add_extension(
            x509.SubjectAlternativeName([x509.UniformResourceIdentifier("urn:t")]), critical=False
        )
        .sign(key, hashes.SHA256())
    )
    folder.mkdir(parents=True, exist_ok=True)
    c, k = folder / f"cert{days}{past}.pem", folder / f"key{days}{past}.pem"
    c.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    k.write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    return c, k


def test_missing_configured_certificate_is_an_error(tmp_path: Path) -> None:
    cfg = secure_project(
        tmp_path, certificate=tmp_path / "nope.der", private_key=tmp_path / "nope.pem"
    )
    with pytest.raises(OpcuaSecurityError, match="cannot read"):
        _start(cfg)


def test_certificate_without_key_is_an_error(tmp_path: Path) -> None:
    cert, _key = _self_signed(tmp_path)
    with pytest.raises(OpcuaSecurityError, match="both 'certificate' and 'private_key'"):
        _start(secure_project(tmp_path, certificate=cert))


def test_mismatched_key_is_an_error(tmp_path: Path) -> None:
    cert, _k = _self_signed(tmp_path / "a")
    _c, key = _self_signed(tmp_path / "b")
    with pytest.raises(OpcuaSecurityError, match="does not belong to the private key"):
        _start(secure_project(tmp_path, certificate=cert, private_key=key))


def test_expired_certificate_is_an_error(tmp_path: Path) -> None:
    cert, key = _self_signed(tmp_path, past=True)
    with pytest.raises(OpcuaSecurityError, match="expired"):
        _start(secure_project(tmp_path, certificate=cert, private_key=key))


def test_not_a_certificate_is_an_error(tmp_path: Path) -> None:
    _c, key = _self_signed(tmp_path)
    bad = tmp_path / "bad.der"
    bad.write_bytes(b"not a certificate")
    with pytest.raises(OpcuaSecurityError, match="not a PEM or DER"):
        _start(secure_project(tmp_path, certificate=bad, private_key=key))


def test_no_way_to_log_in_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(OpcuaSecurityError, match="no client could log in"):
        _start(project(tmp_path, anonymous="off"))


@pytest.fixture(scope="module")
def locked(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningServer]:
    """A configured certificate, both endpoints, and no anonymous sessions."""
    folder = tmp_path_factory.mktemp("opcua-locked")
    cert, key = _self_signed(folder)
    cfg = secure_project(folder, certificate=cert, private_key=key, anonymous="off")
    with running(cfg) as server:
        yield server


def test_configured_certificate_gives_the_application_uri(
    locked: RunningServer, client: ClientProcess, tmp_path: Path
) -> None:
    assert locked.server.credentials is not None
    assert locked.server.credentials.application_uri == "urn:t"  # from the certificate
    assert not locked.server.credentials.generated
    client.run("connect", locked.url, OTTO[0], OTTO[2], str(tmp_path / "client"))
    assert client.run("read", "ns=2;s=t.real_rw")[1] == "Good"
    client.run("disconnect")


def test_anonymous_off_refuses_anonymous_sessions(
    locked: RunningServer, client: ClientProcess, tmp_path: Path
) -> None:
    eps = client.run("endpoints", locked.url)
    assert [tokens for _p, _m, tokens in eps] == [["UserName"], ["UserName"]]
    for secure_dir in (None, str(tmp_path / "client")):
        with pytest.raises(ClientError) as err:
            client.run("connect", locked.url, None, None, secure_dir)
        assert err.value.status == "BadIdentityTokenRejected"
    client.run("connect", locked.url, OTTO[0], OTTO[2])
    assert client.run("read", "ns=2;s=t.real_rw")[1] == "Good"
    client.run("disconnect")

"""The trust list of client certificates (``comm.opcua.trusted_clients``), over real
secure sessions from a client process."""

from __future__ import annotations

import asyncio
import logging
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from asyncua.crypto.cert_gen import setup_self_signed_certificate
from cryptography.x509.oid import ExtendedKeyUsageOID

from plc_runtime.comm.opcua.security import OpcuaSecurityError
from plc_runtime.comm.opcua.trust import VALIDATOR_LOGGERS
from plc_runtime.project.loader import loads
from tests.comm.opcua_client_worker import ClientError, ClientProcess
from tests.comm.opcua_support import RunningServer, running
from tests.comm.test_opcua_security import OTTO, secure_project
from tests.comm.test_opcua_security import _start as _start_server

CLIENT_URI = "urn:plc-runtime:test-client"  # what the client worker announces


def make_client_cert(folder: Path, uri: str = CLIENT_URI) -> Path:
    """A client certificate and key in ``folder``, as the worker would make and then reuse."""
    folder.mkdir(parents=True, exist_ok=True)
    cert = folder / "client_cert.der"
    asyncio.run(
        setup_self_signed_certificate(
            folder / "client_key.pem",
            cert,
            uri,
            "localhost",
            [ExtendedKeyUsageOID.CLIENT_AUTH],
            {"organizationName": "t"},
        )
    )
    return cert


@pytest.fixture(scope="module")
def client() -> Iterator[ClientProcess]:
    proc = ClientProcess()
    yield proc
    proc.close()


@pytest.fixture(scope="module")
def trusted(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[RunningServer, Path]]:
    """A server trusting one client certificate; yields it and that client's folder."""
    base = tmp_path_factory.mktemp("opcua-trust")
    good = base / "good-client"
    trust = base / "trusted"
    trust.mkdir()
    shutil.copy(make_client_cert(good), trust / "good-client.der")
    with running(secure_project(base, trusted_clients=trust)) as server:
        yield server, good


def test_a_trusted_client_certificate_opens_a_session(
    trusted: tuple[RunningServer, Path], client: ClientProcess
) -> None:
    rs, good = trusted
    client.run("connect", rs.url, OTTO[0], OTTO[2], str(good))
    assert client.run("write", [("ns=2;s=t.real_rw", 2.5, "Float")]) == ["Good"]
    client.run("disconnect")


def test_an_unknown_client_certificate_is_refused(
    trusted: tuple[RunningServer, Path],
    client: ClientProcess,
    tmp_path: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    rs, _ = trusted
    # a fresh self-signed certificate with the same URI: well-formed, not trusted
    with (
        caplog.at_level(logging.WARNING, logger="plc_runtime.comm.opcua"),
        pytest.raises(ClientError) as err,
    ):
        client.run("connect", rs.url, OTTO[0], OTTO[2], str(tmp_path / "stranger"))
    assert err.value.status == "BadCertificateUntrusted"
    assert f"client certificate of {CLIENT_URI}" in caplog.text
    assert "BadCertificateUntrusted" in caplog.text
    # asyncua's traceback of the same refusal is not shown beside our line
    assert not [r for r in caplog.records if r.name in VALIDATOR_LOGGERS]


def test_asyncua_validator_logs_are_left_alone_outside_our_checks_and_after_stop(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """Another asyncua user in the same process (a client validating a server, say) keeps
    its validator's log while the server runs; after the server stops, the loggers are as
    they were before it started."""
    loggers = [logging.getLogger(name) for name in VALIDATOR_LOGGERS]
    before = [(lg.level, list(lg.filters), lg.disabled) for lg in loggers]
    trust = tmp_path / "trusted"
    trust.mkdir()
    shutil.copy(make_client_cert(tmp_path / "client"), trust / "client.der")
    with caplog.at_level(logging.WARNING), running(secure_project(tmp_path, trusted_clients=trust)):
        for lg in loggers:
            lg.warning("someone else's certificate check")
        got = [r.name for r in caplog.records if r.msg == "someone else's certificate check"]
        assert got == list(VALIDATOR_LOGGERS)
    assert [(lg.level, list(lg.filters), lg.disabled) for lg in loggers] == before


def test_none_endpoint_sessions_carry_no_certificate_and_still_work(
    trusted: tuple[RunningServer, Path], client: ClientProcess
) -> None:
    rs, _ = trusted
    client.run("connect", rs.url, None, None, None)  # anonymous, None endpoint
    assert client.run("read", "ns=2;s=t.real_rw")[1] == "Good"
    client.run("disconnect")


def _start(trust: Path, base: Path) -> None:
    _start_server(secure_project(base, trusted_clients=trust))


def test_a_missing_trust_folder_stops_the_start(tmp_path: Path) -> None:
    with pytest.raises(OpcuaSecurityError, match="is not a folder"):
        _start(tmp_path / "nope", tmp_path)


def test_a_file_that_is_not_a_certificate_stops_the_start(tmp_path: Path) -> None:
    trust = tmp_path / "trusted"
    trust.mkdir()
    (trust / "notes.txt").write_text("who to trust")
    with pytest.raises(OpcuaSecurityError, match=r"not certificates \(notes.txt\)"):
        _start(trust, tmp_path)
    (trust / "notes.txt").unlink()
    (trust / "broken.der").write_bytes(b"\x30\x03junk")
    with pytest.raises(OpcuaSecurityError, match=r"broken\.der is not a readable certificate"):
        _start(trust, tmp_path)


def test_the_setting_is_read_relative_to_the_project_file(tmp_path: Path) -> None:
    from tests.test_config import BASE

    text = BASE + "comm:\n  opcua:\n    trusted_clients: pki/trusted\n"
    cfg = loads(text, str(tmp_path / "p.yaml"), base_dir=tmp_path)
    assert cfg.opcua.trusted_clients == tmp_path / "pki" / "trusted"
    assert loads(BASE).opcua.trusted_clients is None

"""``comm.web`` in the project file and ``--web-port``: defaults, overrides, refusals."""

from __future__ import annotations

import textwrap

import pytest

from plc_runtime.project.loader import ConfigError, loads, with_overrides

BASE = """\
tasks:
  - name: main
    interval_ms: 10
tags:
  - name: t.x
    type: REAL
"""


def load_with(comm_web: str) -> object:
    return loads(BASE + "comm:\n  web:\n" + textwrap.indent(textwrap.dedent(comm_web), "    "),
                 filename="p.yaml")


def test_default_is_enabled_on_loopback_8080() -> None:
    web = loads(BASE, filename="p.yaml").web
    assert (web.enabled, web.host, web.port, web.certificate) == (True, "127.0.0.1", 8080, None)


def test_settings_are_read() -> None:
    cfg = load_with("enabled: false\nhost: 0.0.0.0\nport: 9090\n")
    assert (cfg.web.enabled, cfg.web.host, cfg.web.port) == (False, "0.0.0.0", 9090)


@pytest.mark.parametrize(("text", "words"), [
    ("host: plc.local\n", "not an IP address"),
    ("port: 70000\n", "65535"),
    ("certificate: web.crt\n", "private_key"),
    ("nonsense: 1\n", "nonsense"),
])
def test_refused_with_where_and_why(text: str, words: str) -> None:
    with pytest.raises(ConfigError) as exc:
        load_with(text)
    messages = [str(i) for i in exc.value.issues]
    assert any(words in m and m.startswith("p.yaml:") for m in messages), messages


def test_tls_paths_are_relative_to_the_project_file() -> None:
    cfg = load_with("certificate: web.crt\nprivate_key: web.key\n")
    assert cfg.web.certificate is not None and cfg.web.certificate.name == "web.crt"
    assert cfg.web.private_key is not None and cfg.web.private_key.is_absolute()


def test_web_port_override() -> None:
    cfg = loads(BASE, filename="p.yaml")
    assert with_overrides(cfg, web_port=0).web.port == 0
    assert with_overrides(cfg, web_enabled=False).web.enabled is False
    assert with_overrides(cfg, host="0.0.0.0").web.host == "0.0.0.0"
    with pytest.raises(ValueError, match=r"0\.\.65535"):
        with_overrides(cfg, web_port=65536)

"""``validate(config)``: the programs and the driver bound against a scratch image, nothing
built or started beyond that (``plc-runtime check`` runs on it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import pytest

from plc_runtime.cli import main
from plc_runtime.image.tags import ProcessImage
from plc_runtime.io import DRIVERS, IODriver
from plc_runtime.project import ConfigError, loads, validate
from plc_runtime.scan import engine

PROJECT = """
tasks:
  - {name: main, interval_ms: 10, programs: [a, b]}
programs:
  - {name: a, class: 'tests.programs_for_tests.engine_progs:BadBinding'}
  - {name: b, class: 'tests.programs_for_tests.engine_progs:Echo'}
io: {driver: DRIVER}
tags:
  - {name: t.in, type: REAL, access: readwrite}
  - {name: t.echo, type: REAL}
"""


class HardwareDriver(IODriver):
    """Stands for a driver that opens a device when built: check must not build it."""

    opened: ClassVar[list[str]] = []
    checked: ClassVar[list[str]] = []

    def __init__(self, params: Any) -> None:
        super().__init__(params)
        HardwareDriver.opened.append("device")

    @classmethod
    def for_check(cls, params: Any) -> IODriver:
        cls.checked.append("dry")
        return _BindsMissing(params)


class _BindsMissing(IODriver):
    def bind(self, image: ProcessImage) -> None:
        image.layout.slot("dev.missing")


@pytest.fixture
def hw_driver(monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setitem(DRIVERS, "hw", f"{__name__}:HardwareDriver")
    HardwareDriver.opened.clear()
    HardwareDriver.checked.clear()
    return "hw"


def test_validate_reports_every_binding_failure_without_an_engine(
    hw_driver: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_engine(*_a: object, **_k: object) -> None:
        raise AssertionError("validate built a ScanEngine")

    monkeypatch.setattr(engine.ScanEngine, "__init__", no_engine)
    cfg = loads(PROJECT.replace("DRIVER", hw_driver), filename="p.yaml")
    with pytest.raises(ConfigError) as exc:
        validate(cfg)
    text = [str(i) for i in exc.value.issues]
    # the bad program (line 5) and the driver (line 7), both; the good program is silent
    assert len(text) == 2, text
    assert text[0] == "p.yaml:5:5: program 'a': setup failed: UnknownTag: no tag named 't.missing'"
    assert text[1].startswith("p.yaml:7:5: io: driver 'hw' cannot bind:"), text[1]
    assert "dev.missing" in text[1]
    assert HardwareDriver.checked == ["dry"] and HardwareDriver.opened == []


def test_check_does_not_open_the_driver_or_the_data_folder(
    hw_driver: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p = tmp_path / "p.yaml"
    p.write_text(PROJECT.replace("DRIVER", hw_driver)
                 .replace("BadBinding", "Counter").replace("[a, b]", "[b]")
                 .replace("  - {name: a, class: 'tests.programs_for_tests.engine_progs:Counter'}\n",
                          ""))
    rc = main(["check", str(p)])
    out = capsys.readouterr()
    assert rc == 2, out  # the dry driver binds a missing tag: reported like any binding
    assert "io: driver 'hw' cannot bind" in out.err
    assert HardwareDriver.opened == [] and HardwareDriver.checked == ["dry"]
    assert not (tmp_path / ".plc-data").exists()

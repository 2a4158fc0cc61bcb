"""The `sim` I/O driver end to end: project file -> engine on the virtual clock -> plant."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.image.tags import Layout, ProcessImage
from plc_runtime.io.sim import SimDriver, SimTags
from plc_runtime.project.loader import ConfigError, PlcConfig, load
from plc_runtime.testing import PlcHarness
from sim_plant.ground import SpeedProfile
from sim_plant.sensors import FlowmeterParams, SensorFault, SensorParams

HERE = Path(__file__).parent
PROJECT = HERE / "sim_project.yaml"
ROOT = HERE.parents[1]
K_NOZZLE = 0.40 / math.sqrt(3.0)  # ISO 110-01
F32 = 1e-6  # REAL tags hold float32


def quiet_params(**kw: object) -> SimDriver.Params:
    return SimDriver.Params(
        pressure_sensor=SensorParams(noise_std=0.0),
        flow_sensor=FlowmeterParams(noise_std=0.0),
        **kw,  # type: ignore[arg-type]
    )


def harness(tmp_path: Path, params: SimDriver.Params | None = None) -> PlcHarness:
    return PlcHarness(PROJECT, driver=SimDriver(params or quiet_params()), data_dir=tmp_path)


def hand_pressure(cmd_pct: float, k_open: float) -> float:
    """Steady line pressure, from the pump curve and the orifice law written out here."""
    s, p0, qf = cmd_pct / 100, 10.0, 16.0

    def pump(p: float) -> float:  # p = p0 (s^2 - 0.5 s q/qf - 0.5 (q/qf)^2)
        a, b, c = 0.5 / qf**2, 0.5 * s / qf, p / p0 - s * s
        return (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a) if c < 0 else 0.0

    return brentq(lambda p: pump(p) - k_open * math.sqrt(p), 1e-12, p0 * s * s, xtol=1e-13)


def test_steady_state_reaches_the_tags(tmp_path: Path) -> None:
    with harness(tmp_path) as plc:
        plc.write("op.pump_cmd", 70.0)
        plc.run_for(6.0)
        p = hand_pressure(70.0, 12 * K_NOZZLE + 0.5)
        q = 12 * K_NOZZLE * math.sqrt(p)
        assert plc.read("sim.pressure_true") == pytest.approx(p, rel=F32)
        assert plc.read("sim.flow_true") == pytest.approx(q, rel=F32)
        assert plc.read("sim.pump_speed_actual") == pytest.approx(70.0, rel=F32)
        # the readings are the S7 words of the true values, scaled back
        raw_p, raw_q = plc.read("io.pressure_raw"), plc.read("io.flow_raw")
        assert raw_p == round(p / 10 * 27648)
        assert raw_q == round(q / 10 * 27648)
        assert plc.read("spray.pressure_pv") == pytest.approx(raw_p * 10 / 27648, rel=F32)
        assert plc.read("spray.flow_pv") == pytest.approx(raw_q * 10 / 27648, rel=F32)
        assert plc.snapshot().faults == frozenset()


def test_noise_is_seeded_and_the_true_values_do_not_depend_on_it(tmp_path: Path) -> None:
    names = ["spray.pressure_pv", "spray.flow_pv", "sim.pressure_true"]

    def run(seed: int, sub: str) -> dict[str, np.ndarray]:
        plc = PlcHarness(
            PROJECT, driver=SimDriver(SimDriver.Params(seed=seed)), data_dir=tmp_path / sub
        )
        plc.write("op.pump_cmd", 60.0)
        rec = plc.record(names, 2.0)
        plc.close()
        return rec

    a, b, c = run(5, "a"), run(5, "b"), run(6, "c")
    for n in names:
        assert np.array_equal(a[n], b[n])
    assert not np.array_equal(a["spray.pressure_pv"], c["spray.pressure_pv"])
    assert np.array_equal(a["sim.pressure_true"], c["sim.pressure_true"])
    # the noise has the declared size: 0.01 bar on the pressure once settled
    err = a["spray.pressure_pv"][100:] - a["sim.pressure_true"][100:]
    assert 0.006 < float(np.std(err)) < 0.014


def test_the_driver_only_depends_on_t_and_dt(tmp_path: Path) -> None:
    # the engine on the virtual clock, and the driver stepped by hand with the same t/dt
    # sequence, give the same numbers: nothing in it reads a clock
    with PlcHarness(PROJECT, driver=SimDriver(), data_dir=tmp_path) as plc:
        plc.force("spray.pump_speed", 0.0)
        plc.write("op.pump_cmd", 55.0)
        rec = plc.record(["spray.pressure_pv", "spray.flow_pv"], 1.0)
    cfg = load(PROJECT)
    image = ProcessImage(Layout(cfg.tags))
    drv = SimDriver()
    drv.bind(image)  # as the engine does: before the program ran, sections still closed
    pv = []
    for i in range(len(rec["t"])):
        drv.read_inputs(i * 0.01, 0.0 if i == 0 else 0.01)
        image.set("spray.pump_speed", 55.0)  # what the program writes in every scan
        for j in (1, 2, 3):
            image.set(f"spray.section_{j}", True)
        drv.write_outputs()
        pv.append(image.get("spray.pressure_pv"))
    assert np.array_equal(np.array(pv), rec["spray.pressure_pv"])


def test_wire_break_from_the_fault_tag_is_reported(tmp_path: Path) -> None:
    with harness(tmp_path) as plc:
        plc.write("op.pump_cmd", 60.0)
        plc.run_for(2.0)
        plc.write("sim.fault_pressure", int(SensorFault.WIRE_BREAK))
        plc.scan()
        assert plc.read("io.pressure_raw") == 32767
        assert plc.read("spray.pressure_pv") == pytest.approx(32767 / 27648 * 10, rel=F32)
        assert plc.snapshot().faults == {"spray.pressure_pv", "io.pressure_raw"}
        plc.write("sim.fault_pressure", 0)
        plc.scan()
        assert plc.read("io.pressure_raw") == round(plc.read("sim.pressure_true") / 10 * 27648)
        assert plc.snapshot().faults == frozenset()


def test_stuck_and_drift_are_not_seen_by_the_plc_unless_asked(tmp_path: Path) -> None:
    with harness(tmp_path) as plc:
        drv = plc.engine.driver
        assert isinstance(drv, SimDriver)
        plc.write("op.pump_cmd", 60.0)
        plc.run_for(3.0)
        drv.set_fault("flow", SensorFault.STUCK)
        frozen = plc.read("io.flow_raw")
        plc.write("op.pump_cmd", 80.0)
        plc.run_for(2.0)
        assert plc.read("io.flow_raw") == frozen
        assert plc.read("sim.flow_true") > frozen / 27648 * 10 + 0.5
        assert plc.read("sim.fault_flow") == 1  # the control tag shows the injected fault
        assert plc.snapshot().faults == frozenset()
        drv.set_fault("flow", SensorFault.NONE)
        plc.write("sim.fault_pressure", int(SensorFault.DRIFT))
        plc.run_for(10.0)  # 0.05 bar/s for 10 s
        drift = plc.read("spray.pressure_pv") - plc.read("sim.pressure_true")
        assert drift == pytest.approx(0.5, abs=0.002)
    with harness(tmp_path, quiet_params(report_all_faults=True)) as plc:
        plc.engine.driver.set_fault("flow", 1)  # type: ignore[attr-defined]
        plc.scan()
        assert plc.snapshot().faults == {"spray.flow_pv", "io.flow_raw"}


def test_clogging_from_tags_and_from_the_driver(tmp_path: Path) -> None:
    with harness(tmp_path) as plc:
        drv = plc.engine.driver
        assert isinstance(drv, SimDriver)
        plc.write("op.pump_cmd", 70.0)
        plc.write_many({"sim.clog_nozzle": 1, "sim.clog_pct": 100.0})  # nozzle 1 blocked
        plc.run_for(6.0)
        assert drv.clog[0] == 1.0 and sum(drv.clog) == 1.0
        p = hand_pressure(70.0, 11 * K_NOZZLE + 0.5)
        assert plc.read("sim.pressure_true") == pytest.approx(p, rel=F32)
        assert plc.read("sim.flow_true") == pytest.approx(11 * K_NOZZLE * math.sqrt(p), rel=F32)
        drv.set_clog(0.5, section=3)  # nozzles 9..12 half blocked
        plc.run_for(6.0)
        k = (3 + 4 + 2) * K_NOZZLE
        p = hand_pressure(70.0, k + 0.5)
        assert plc.read("sim.flow_true") == pytest.approx(k * math.sqrt(p), rel=F32)
        plc.write_many({"sim.clog_nozzle": 0, "sim.clog_pct": 0.0})  # all clean again
        plc.scan()
        assert drv.clog == (0.0,) * 12
        with pytest.raises(ValueError, match="from 1 to 12"):
            drv.set_clog(0.5, nozzles=[13])
        with pytest.raises(ValueError, match=r"within 0\.\.1"):
            drv.set_clog(1.5)


def test_section_valves_and_bypass_from_the_program_and_tags(tmp_path: Path) -> None:
    with harness(tmp_path) as plc:
        plc.write_many({"op.pump_cmd": 70.0, "op.section_3": False, "spray.bypass_pct": 0.0})
        plc.run_for(6.0)
        p = hand_pressure(70.0, 8 * K_NOZZLE)
        assert plc.read("sim.pressure_true") == pytest.approx(p, rel=F32)
        assert plc.read("sim.flow_true") == pytest.approx(8 * K_NOZZLE * math.sqrt(p), rel=F32)


def test_stop_puts_the_outputs_to_safe_values_and_the_line_drains(tmp_path: Path) -> None:
    with harness(tmp_path) as plc:
        plc.write("op.pump_cmd", 80.0)
        plc.run_for(3.0)
        assert plc.read("sim.pressure_true") > 3.0
        plc.command("stop")
        plc.run_for(3.0)
        assert plc.read("spray.pump_speed") == 0.0
        assert plc.read("sim.pump_speed_actual") < 0.1
        # sections closed: only the bypass drains the line
        assert plc.read("sim.flow_true") == 0.0
        assert plc.read("sim.pressure_true") < 0.05


def test_ground_speed_profile_speed_command_and_rate(tmp_path: Path) -> None:
    with harness(tmp_path) as plc:
        drv = plc.engine.driver
        assert isinstance(drv, SimDriver)
        plc.run_for(1.005)
        assert plc.read("robot.speed") == pytest.approx(1.0, abs=0.011)  # 0 -> 2 km/h in 2 s
        plc.run_for(2.0)
        assert plc.read("robot.speed") == pytest.approx(2.0)
        plc.write("sim.speed_cmd", 3.0)  # ramps at 1 km/h per s
        plc.run_for(0.5)
        assert plc.read("robot.speed") == pytest.approx(2.5, abs=0.011)
        plc.run_for(1.0)
        assert plc.read("robot.speed") == pytest.approx(3.0)
        drv.set_speed_profile([[0.0, 3.0], [4.0, 1.0]])  # from now: 3 -> 1 km/h in 4 s
        plc.run_for(2.0)
        assert plc.read("robot.speed") == pytest.approx(2.0, abs=0.006)
        drv.set_speed(1.5, accel_kmh_s=100.0)
        plc.write("op.pump_cmd", 60.0)
        plc.run_for(5.0)
        flow = plc.read("sim.flow_true")
        assert plc.read("robot.speed") == 1.5
        assert plc.read("sim.rate_true") == pytest.approx(600 * flow / (1.5 * 6.0), rel=1e-5)
        assert drv.rate_l_per_ha == pytest.approx(600 * flow / (1.5 * 6.0), rel=1e-5)
        with pytest.raises(ValueError, match=">= 0 km/h"):
            drv.set_speed(-1.0)


def test_default_project_binds_with_the_default_params(tmp_path: Path) -> None:
    with PlcHarness(PROJECT_FILE, driver=SimDriver(), data_dir=tmp_path) as plc:
        drv = plc.engine.driver
        assert isinstance(drv, SimDriver)
        bound = drv.bound_tags()
        for role in ("pressure_pv", "flow_pv", "pump_speed"):
            assert bound[role] == getattr(SimTags(), role)
        plc.run_for(1.0)
        assert plc.read("spray.pressure_pv") > 0.0  # the default program sprays


def with_io(cfg: PlcConfig, **params: object) -> PlcConfig:
    return replace(cfg, io=replace(cfg.io, params=SimDriver.Params(**params)))  # type: ignore[arg-type]


def test_params_come_from_the_project_file(tmp_path: Path) -> None:
    text = PROJECT.read_text().replace(
        "    seed: 42\n",
        "    seed: 42\n"
        "    plant:\n"
        "      pump: {drive_tau_s: 0.3}\n"
        "      boom: {nozzle: 110-02}\n"
        "    flow_sensor: {noise_std: 0.0}\n"
        "    report_all_faults: true\n"
        "    tags: {robot_speed: ''}\n",
    )
    path = tmp_path / "p.yaml"
    path.write_text(text)
    cfg = load(path)
    p = cfg.io.params
    assert isinstance(p, SimDriver.Params)
    assert p.plant.pump.drive_tau_s == 0.3 and p.plant.pump.shutoff_bar == 10.0
    assert p.plant.boom.nozzle == "110-02"
    assert p.flow_sensor.noise_std == 0.0 and p.flow_sensor.tau_s == 0.1  # flowmeter defaults
    assert p.speed_profile == ((0.0, 0.0), (2.0, 2.0))
    with PlcHarness(cfg, data_dir=tmp_path) as plc:
        assert "robot_speed" not in plc.engine.driver.bound_tags()  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("params", "msg"),
    [
        ("    seeed: 1\n", "unknown parameter 'seeed'; did you mean 'seed'"),
        ("    speed_profile: [[0, 1], [0, 2]]\n", "increase strictly"),
        ("    tags: {sections: [a, b]}\n", "lists 2 tag(s) but the boom has 3"),
        ("    plant: {pump: {curve_linear: 2}}\n", "curve_linear"),
    ],
)
def test_bad_params_are_refused_at_load(tmp_path: Path, params: str, msg: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(PROJECT.read_text().replace("    seed: 42\n", params))
    with pytest.raises(ConfigError) as err:
        load(path)
    assert msg in str(err.value)
    assert "p.yaml:" in str(err.value)


@pytest.mark.parametrize(
    ("edit", "msg"),
    [
        # a loop tag missing
        (("  - {name: spray.flow_pv, type: REAL, unit: L/min}\n", ""),
         "tag 'spray.flow_pv' (tags.flow_pv) is not declared"),
        # a tag of the wrong type
        (("  - {name: io.pressure_raw, type: INT}", "  - {name: io.pressure_raw, type: REAL}"),
         "'io.pressure_raw' (tags.pressure_raw) must be INT or DINT, but it is REAL"),
        (("  - {name: spray.section_2, type: BOOL, safe: false}",
          "  - {name: spray.section_2, type: INT, safe: 0}"),
         "must be BOOL"),
        # a name given explicitly must exist
        (("    seed: 42\n", "    tags: {pressure_raw: io.p_raw}\n"),
         "tag 'io.p_raw' (tags.pressure_raw) is not declared"),
    ],
)
def test_bind_refuses_missing_and_mistyped_tags(
    tmp_path: Path, edit: tuple[str, str], msg: str
) -> None:
    text = PROJECT.read_text()
    assert edit[0] in text
    path = tmp_path / "p.yaml"
    path.write_text(text.replace(edit[0], edit[1]))
    with pytest.raises(ConfigError) as err:
        PlcHarness(path, data_dir=tmp_path)
    assert msg in str(err.value)
    assert "io: driver 'sim' cannot bind" in str(err.value)


def test_optional_default_tags_may_be_absent(tmp_path: Path) -> None:
    text = PROJECT.read_text()
    keep = [ln for ln in text.splitlines(keepends=True) if "name: sim." not in ln
            and "name: io." not in ln]
    path = tmp_path / "p.yaml"
    path.write_text("".join(keep))
    with PlcHarness(path, data_dir=tmp_path) as plc:
        bound = plc.engine.driver.bound_tags()  # type: ignore[attr-defined]
        assert not any(n.startswith(("sim.", "io.")) for n in bound.values())
        plc.write("op.pump_cmd", 50.0)
        plc.run_for(1.0)
        assert plc.read("spray.flow_pv") > 1.0


def test_settle_starts_a_run_at_the_operating_point(tmp_path: Path) -> None:
    with harness(tmp_path) as plc:
        drv = plc.engine.driver
        assert isinstance(drv, SimDriver)
        plc.write("op.pump_cmd", 65.0)
        plc.scan(2)  # the program has put 65 % on the pump output
        out = drv.settle()
        p = hand_pressure(65.0, 12 * K_NOZZLE + 0.5)
        assert out.pressure_bar == pytest.approx(p, rel=1e-9)
        rec = plc.record(["sim.pressure_true", "spray.pressure_pv"], 1.0)
        assert np.allclose(rec["sim.pressure_true"], p, rtol=1e-6)  # no transient
        assert np.allclose(rec["spray.pressure_pv"], p, atol=10 / 27648)


def test_method_arguments_are_checked(tmp_path: Path) -> None:
    drv = SimDriver()
    with pytest.raises(ValueError, match="unknown sensor 'temp'"):
        drv.set_fault("temp", 1)
    with pytest.raises(ValueError, match="unknown sensor fault 9"):
        drv.set_fault("flow", 9)
    with pytest.raises(ValueError, match=r"section must be within 1\.\.3"):
        drv.set_clog(0.5, section=4)
    with pytest.raises(ValueError, match="bypass opening"):
        drv.set_bypass(1.5)
    assert isinstance(drv.speed_profile, SpeedProfile)


def test_flow_reading_stays_in_its_range_with_the_pump_off(tmp_path: Path) -> None:
    """The default (noisy) flowmeter at zero flow: spray.flow_pv is never below 0 L/min,
    the bottom of its range, and its raw word never below 0."""
    with harness(tmp_path, SimDriver.Params()) as plc:
        plc.write("op.pump_cmd", 0.0)
        trend = plc.record(["spray.flow_pv", "io.flow_raw", "sim.flow_true"], seconds=3.0)
        assert float(np.max(trend["sim.flow_true"])) == 0.0
        assert float(np.min(trend["spray.flow_pv"])) == 0.0
        assert float(np.min(trend["io.flow_raw"])) == 0
        assert float(np.max(trend["spray.flow_pv"])) > 0.0  # noise still shows above zero

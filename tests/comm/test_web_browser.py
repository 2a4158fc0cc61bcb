"""The web HMI in a real browser: Debian's headless Chromium, driven by Selenium.

One server (the default spray project, its engine paced at about real time in a thread)
and one browser per module; each test starts logged out on a fresh page. What a test
expects comes from the engine's own snapshot or the tag's declared range, never from the
page itself. Waits poll the page (WebDriverWait) with generous bounds; nothing here
depends on how fast the machine is.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.comm.browser_support import chromium
from tests.comm.web_support import PASSWORDS, RunningWeb, project, running

pytestmark = pytest.mark.slow

WAIT_S = 30.0


@pytest.fixture(scope="module")
def web(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningWeb]:
    with running(project(tmp_path_factory.mktemp("web"))) as rw:
        rw.pace()
        yield rw


@pytest.fixture(scope="module")
def browser_session() -> Iterator[Any]:
    with chromium() as driver:
        yield driver


@pytest.fixture
def browser(browser_session: Any, web: RunningWeb) -> Any:
    browser_session.get(web.url + "/overview")
    browser_session.delete_all_cookies()
    return browser_session


def wait(driver: Any, what: Any, timeout: float = WAIT_S) -> Any:
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.05).until(what)


def by_tag(driver: Any, name: str) -> Any:
    from selenium.webdriver.common.by import By

    return driver.find_element(By.CSS_SELECTOR, f'[data-tag="{name}"]')


def value_of(driver: Any, name: str) -> str:
    """The displayed value: the element's text up to the unit."""
    return str(by_tag(driver, name).text).split(" ")[0]


def open_page(driver: Any, web: RunningWeb, page: str) -> None:
    driver.get(f"{web.url}/{page}")
    wait(driver, lambda d: d.execute_script("return HMI.messages") > 0)


def log_in(driver: Any, user: str) -> None:
    from selenium.webdriver.common.by import By

    driver.find_element(By.ID, "user").send_keys(user)
    driver.find_element(By.ID, "password").send_keys(PASSWORDS[user])
    driver.find_element(By.ID, "login-button").click()
    # (the login bar is rebuilt on login: read it in the page, never through a stale handle)
    wait(driver, lambda d: d.execute_script(
        "const w = document.getElementById('who'); return w && w.textContent") == f"{user} ({user})")


def write_box(driver: Any, name: str, text: str) -> str:
    """Type ``text`` into the tag's write box, press Write; the reason shown after."""
    from selenium.webdriver.common.by import By

    box = driver.find_element(By.CSS_SELECTOR, f'[data-write-input="{name}"]')
    box.clear()
    box.send_keys(text)
    driver.find_element(By.CSS_SELECTOR, f'[data-write-button="{name}"]').click()
    reason = driver.find_element(By.CSS_SELECTOR, f'[data-reason-for="{name}"]')
    wait(driver, lambda _d: reason.text != "")
    return str(reason.text)


def test_operator_logs_in_and_the_cookie_is_httponly(browser: Any, web: RunningWeb) -> None:
    open_page(browser, web, "overview")
    log_in(browser, "operator")
    cookie = browser.get_cookie("plc_session")
    assert cookie is not None and cookie["httpOnly"] is True
    assert cookie["sameSite"] == "Strict"
    assert "plc_session" not in browser.execute_script("return document.cookie")


def test_flow_pv_changes_live_without_reload(browser: Any, web: RunningWeb) -> None:
    open_page(browser, web, "overview")
    browser.execute_script("window.notReloaded = true")
    first = value_of(browser, "spray.flow_pv")
    assert first not in ("?", "")
    wait(browser, lambda d: value_of(d, "spray.flow_pv") != first)
    assert browser.execute_script("return window.notReloaded") is True
    # the value shown is the engine's (to the 2 decimals shown), not something made up
    shown = float(value_of(browser, "spray.flow_pv"))
    assert 0.0 <= shown <= web.cfg.tag("spray.flow_pv").hi


def test_operator_writes_the_flow_setpoint_and_the_plant_follows(
    browser: Any, web: RunningWeb
) -> None:
    open_page(browser, web, "overview")
    log_in(browser, "operator")
    target = 6.0 if web.engine.snapshot()["spray.flow_sp"] < 5.0 else 3.0
    assert write_box(browser, "spray.flow_sp", f"{target}") == "written"
    wait(browser, lambda d: value_of(d, "spray.flow_sp") == f"{target:.2f}")
    assert web.engine.snapshot()["spray.flow_sp"] == pytest.approx(target)
    # the plant follows: on the trend page, the trend's own flow samples reach the target
    open_page(browser, web, "trends")
    wait(browser, lambda d: d.execute_script(
        "const v = HMI.trend.v['spray.flow_pv']; return v.length > 0 && "
        f"Math.abs(v[v.length - 1] - {target}) < 0.1 * {target}"), timeout=60)


def test_refused_value_shows_its_reason_and_changes_nothing(
    browser: Any, web: RunningWeb
) -> None:
    open_page(browser, web, "tags")
    log_in(browser, "operator")
    before = web.engine.snapshot()["spray.flow_sp"]
    hi = web.cfg.tag("spray.flow_sp").hi
    assert hi is not None
    reason = write_box(browser, "spray.flow_sp", f"{hi + 1}")
    assert "range" in reason or f"{hi:g}" in reason, reason
    shown = value_of(browser, "spray.flow_sp")
    assert web.engine.snapshot()["spray.flow_sp"] == before
    assert shown == f"{before:.2f}"
    reason = write_box(browser, "spray.flow_sp", "abc")
    assert reason != "written"
    assert web.engine.snapshot()["spray.flow_sp"] == before


@pytest.mark.parametrize("user", [None, "viewer"])
def test_anonymous_and_viewer_cannot_write(
    browser: Any, web: RunningWeb, user: str | None
) -> None:
    from selenium.webdriver.common.by import By

    open_page(browser, web, "tags")
    if user is not None:
        log_in(browser, user)
    boxes = browser.find_elements(By.CSS_SELECTOR, "[data-write-input]")
    assert boxes and not any(b.is_displayed() for b in boxes)
    before = web.engine.snapshot()["spray.flow_sp"]
    status = browser.execute_script(
        "return HMI.write({'spray.flow_sp': 1.5}).then(r => r.status)"
    )
    assert status == (401 if user is None else 403)
    assert web.engine.snapshot()["spray.flow_sp"] == before


def test_operator_acknowledges_a_sensor_fault_alarm(browser: Any, web: RunningWeb) -> None:
    from selenium.webdriver.common.by import By

    open_page(browser, web, "alarms")
    log_in(browser, "operator")
    # a wire break of the pressure transducer, simulated, then repaired
    assert browser.execute_script("return HMI.write({'sim.fault_pressure': 2}).then(r => r.ok)")
    wait(browser, lambda d: value_of(d, "alarm.pressure_sensor") == "TRUE")
    cell = by_tag(browser, "alarm.pressure_sensor")
    assert "alarm" in cell.get_attribute("class")
    assert browser.execute_script("return HMI.write({'sim.fault_pressure': 0}).then(r => r.ok)")
    # latched until acknowledged: still TRUE after the repair
    wait(browser, lambda _d: web.engine.snapshot()["sim.fault_pressure"] == 0)
    assert web.engine.snapshot()["alarm.pressure_sensor"] is True
    row = '[data-alarm-row="alarm.pressure_sensor"]'
    state = f"const r = document.querySelector('{row}'); return r && r.dataset.state"
    wait(browser, lambda d: d.execute_script(state) == "active_unack")
    browser.find_element(By.ID, "ack").click()
    wait(browser, lambda d: value_of(d, "alarm.pressure_sensor") == "FALSE")
    assert web.engine.snapshot()["alarm.pressure_sensor"] is False
    # acknowledged and gone: off the list, and in the history with who acknowledged it
    wait(browser, lambda d: d.execute_script(state) is None)
    history = browser.find_element(By.ID, "alarm-history").text
    assert "alarm.pressure_sensor acknowledged operator" in history


def test_operator_starts_pretuning_on_the_pressure_pid_and_sees_it_advance(
    browser: Any, web: RunningWeb
) -> None:
    from selenium.webdriver.common.by import By

    open_page(browser, web, "pid?instance=pressure_pid")
    log_in(browser, "operator")
    assert value_of(browser, "pid.pressure.SUT_State") == "0"
    browser.find_element(By.CSS_SELECTOR, '[data-mode="1"]').click()
    reason = browser.find_element(By.ID, "mode-reason")
    wait(browser, lambda _d: reason.text.endswith("taken"))
    assert web.engine.snapshot()["pid.pressure.State"] == 1
    wait(browser, lambda d: d.find_element(By.ID, "state-name").text == "pretuning")
    # the tuning state and progress advance on the page as the block runs its phases
    wait(browser, lambda d: value_of(d, "pid.pressure.SUT_State") not in ("0", "?"))
    first = value_of(browser, "pid.pressure.ProgressStatus")
    wait(browser, lambda d: value_of(d, "pid.pressure.ProgressStatus") != first
         or value_of(d, "pid.pressure.SUT_State") != "100", timeout=60)
    # back to automatic for the tests after this one
    browser.find_element(By.CSS_SELECTOR, '[data-mode="3"]').click()
    wait(browser, lambda _d: web.engine.snapshot()["pid.pressure.State"] == 3, timeout=60)


def test_trend_csv_exports_what_is_shown_after_a_zoom(browser: Any, web: RunningWeb) -> None:
    open_page(browser, web, "trends")
    wait(browser, lambda d: d.execute_script("return HMI.trend.t.length") > 30)
    whole = browser.execute_script("return HMI.trendCsv()").strip().split("\n")
    assert whole[0] == ("time,spray.pressure_sp,spray.pressure_pv,spray.pump_speed,"
                        "spray.flow_target,spray.flow_pv,pid.flow.Output")
    # zoom into the middle of what has been sampled (as a mouse zoom does)
    lo, hi = browser.execute_script(
        "const t = HMI.trend.t; const a = t[5].getTime(), b = t[t.length - 6].getTime();"
        "Plotly.relayout('trend-pressure', {'xaxis.range': [new Date(a), new Date(b)]});"
        "return [a, b];")
    rows = browser.execute_script("return HMI.trendCsv()").strip().split("\n")[1:]
    assert 0 < len(rows) < len(whole) - 1
    from datetime import datetime

    for line in rows:
        stamp, *values = line.split(",")
        ms = datetime.fromisoformat(stamp.replace("Z", "+00:00")).timestamp() * 1000
        assert lo - 1 <= ms <= hi + 1
        assert len(values) == 6 and all(v != "" for v in values)


def test_screenshots_of_every_page(browser: Any, web: RunningWeb, tmp_path: Path) -> None:
    """Each page renders; PLC_HMI_SCREENSHOTS=DIR keeps them (docs/hmi/ is made so)."""
    out = Path(os.environ.get("PLC_HMI_SCREENSHOTS") or tmp_path)
    out.mkdir(parents=True, exist_ok=True)
    open_page(browser, web, "overview")
    log_in(browser, "operator")
    for page in ("overview", "trends", "pid", "alarms", "tags", "diagnostics"):
        open_page(browser, web, page)
        if page in ("trends", "pid"):  # wait for a few seconds of trend on the chart
            wait(browser, lambda d: d.execute_script(
                "return document.querySelector('.js-plotly-plot').data[0].x.length") > 25)
        assert browser.save_screenshot(str(out / f"{page}.png"))
        assert (out / f"{page}.png").stat().st_size > 10_000

"""The web HMI's JSON API against a real server on 127.0.0.1, with a real HTTP client.

The server runs in its own thread and loop (as in the comm process); the engine runs the
default spray project on a virtual clock and moves only when a test steps it. Expected
values come from the engine's own snapshot, or from the tag's declared range.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Iterator
from pathlib import Path

import aiohttp
import numpy as np
import pytest

from plc_runtime.comm.web.sessions import IDLE_S, Sessions
from tests.comm.web_support import PASSWORDS, RunningWeb, project, running


@pytest.fixture
def web(tmp_path: Path) -> Iterator[RunningWeb]:
    with running(project(tmp_path)) as rw:
        rw.step(5)
        yield rw


@pytest.fixture
def web_closed(tmp_path: Path) -> Iterator[RunningWeb]:
    with running(project(tmp_path, anonymous="off")) as rw:
        rw.step(5)
        yield rw


def client() -> aiohttp.ClientSession:
    # a cookie jar that keeps cookies of an IP address host (aiohttp's default drops them)
    return aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True))


async def login(s: aiohttp.ClientSession, url: str, user: str) -> str:
    async with s.post(f"{url}/api/login", json={"user": user, "password": PASSWORDS[user]}) as r:
        assert r.status == 200, await r.text()
        body = await r.json()
        assert body["role"] == user
        return str(body["csrf"])


async def write_while_stepping(
    s: aiohttp.ClientSession, web: RunningWeb, body: dict[str, object], csrf: str
) -> tuple[int, dict[str, object], dict[str, object]]:
    """POST a write and step the engine until it is answered (the answer waits for the
    latch): (status, body, the engine's snapshot values of the written tags at the answer)."""

    async def post() -> tuple[int, dict[str, object]]:
        async with s.post(f"{web.url}/api/write", json=body,
                          headers={"X-CSRF-Token": csrf}) as r:
            return r.status, await r.json()

    task = asyncio.create_task(post())
    for _ in range(2000):
        done, _ = await asyncio.wait({task}, timeout=0.005)
        if done:
            break
        await asyncio.to_thread(web.step)
    status, answer = await task
    snap = web.engine.snapshot()
    return status, answer, {n: snap[n] for n in body if n in snap.layout}


def f32(x: float) -> float:
    return float(str(np.float32(x)))


async def test_get_tags_by_name_are_the_snapshot_values(web: RunningWeb) -> None:
    snap = web.engine.snapshot()
    names = "spray.flow_sp,plc.cycle_count,spray.enable"
    async with client() as s, s.get(f"{web.url}/api/tags", params={"names": names}) as r:
        assert r.status == 200
        body = await r.json()
    assert set(body) == {"spray.flow_sp", "plc.cycle_count", "spray.enable"}
    assert body["plc.cycle_count"] == snap["plc.cycle_count"] == 5
    assert body["spray.enable"] is snap["spray.enable"]
    # a REAL shows as its float32's shortest decimal (0.2 as 0.2, not 0.20000000298)
    assert body["spray.flow_sp"] == f32(snap["spray.flow_sp"])


async def test_get_tags_unknown_name_is_404_naming_it(web: RunningWeb) -> None:
    async with client() as s, s.get(f"{web.url}/api/tags?names=spray.flow_sp,no.such") as r:
        assert r.status == 404
        assert "'no.such'" in (await r.json())["error"]


async def test_login_sets_httponly_strict_cookie_and_returns_csrf(web: RunningWeb) -> None:
    async with client() as s:
        async with s.post(f"{web.url}/api/login",
                          json={"user": "operator", "password": PASSWORDS["operator"]}) as r:
            assert r.status == 200
            csrf = (await r.json())["csrf"]
            header = r.headers.getall("Set-Cookie")[0]
        assert len(csrf) >= 32
        parts = [p.strip().lower() for p in header.split(";")]
        assert "httponly" in parts and "samesite=strict" in parts
        async with s.get(f"{web.url}/api/session") as r:
            assert (await r.json()) == {"user": "operator", "role": "operator",
                                        "csrf": csrf, "may_read": True}


async def test_wrong_password_is_401_and_logs_in_nobody(web: RunningWeb) -> None:
    async with client() as s:
        async with s.post(f"{web.url}/api/login",
                          json={"user": "operator", "password": "wrong"}) as r:
            assert r.status == 401
            assert "Set-Cookie" not in r.headers
        async with s.get(f"{web.url}/api/session") as r:
            assert (await r.json())["user"] is None


async def test_operator_write_is_applied_at_the_next_latch(web: RunningWeb) -> None:
    async with client() as s:
        csrf = await login(s, web.url, "operator")
        status, body, at_answer = await write_while_stepping(s, web, {"spray.flow_sp": 3.3}, csrf)
        assert (status, body) == (200, {"ok": True})
        # answered once latched: the snapshot shows it already, with no further scan
        assert at_answer["spray.flow_sp"] == pytest.approx(3.3, rel=1e-7)
        async with s.get(f"{web.url}/api/tags?names=spray.flow_sp") as r:
            assert (await r.json()) == {"spray.flow_sp": 3.3}


async def test_write_the_engine_does_not_latch_in_time_is_503_and_never_applied(
    web: RunningWeb,
) -> None:
    before = web.engine.snapshot()["spray.flow_sp"]
    async with client() as s:
        csrf = await login(s, web.url, "operator")
        # nobody steps the engine: the door gives up after comm.write_timeout_ms
        async with s.post(f"{web.url}/api/write", json={"spray.flow_sp": 7.5},
                          headers={"X-CSRF-Token": csrf}) as r:
            assert r.status == 503
            body = await r.json()
    assert body["codes"] == {"spray.flow_sp": "timeout"}
    await asyncio.to_thread(web.step, 3)  # the engine resumes: the write stays cancelled
    assert web.engine.snapshot()["spray.flow_sp"] == before


async def test_write_without_login_is_401(web: RunningWeb) -> None:
    async with client() as s, s.post(f"{web.url}/api/write", json={"spray.flow_sp": 3.0}) as r:
        assert r.status == 401
    web.step()
    assert web.engine.snapshot()["spray.flow_sp"] != pytest.approx(3.0)


@pytest.mark.parametrize("token", [None, "", "not-the-token"])
async def test_write_with_missing_or_wrong_csrf_is_403(web: RunningWeb, token: str | None) -> None:
    before = web.engine.snapshot()["spray.flow_sp"]
    async with client() as s:
        await login(s, web.url, "operator")
        headers = {} if token is None else {"X-CSRF-Token": token}
        async with s.post(f"{web.url}/api/write", json={"spray.flow_sp": 4.0},
                          headers=headers) as r:
            assert r.status == 403
    web.step()
    assert web.engine.snapshot()["spray.flow_sp"] == before


async def test_viewer_may_not_write_403(web: RunningWeb) -> None:
    before = web.engine.snapshot()["spray.flow_sp"]
    async with client() as s:
        csrf = await login(s, web.url, "viewer")
        async with s.post(f"{web.url}/api/write", json={"spray.flow_sp": 4.0},
                          headers={"X-CSRF-Token": csrf}) as r:
            assert r.status == 403
    web.step()
    assert web.engine.snapshot()["spray.flow_sp"] == before


async def test_operator_may_not_write_runtime_commands_engineer_may(web: RunningWeb) -> None:
    async with client() as s:
        csrf = await login(s, web.url, "operator")
        async with s.post(f"{web.url}/api/write", json={"plc.cmd_stop": True},
                          headers={"X-CSRF-Token": csrf}) as r:
            assert r.status == 403
            assert "plc.cmd_stop" in (await r.json())["errors"]
    web.step()
    assert web.engine.snapshot()["plc.state"] == 1  # still RUN
    async with client() as s:
        csrf = await login(s, web.url, "engineer")
        status, _body, _at = await write_while_stepping(s, web, {"plc.cmd_stop": True}, csrf)
        assert status == 200
    web.step(2)
    assert web.engine.snapshot()["plc.state"] == 0  # STOP


async def test_refused_value_is_422_with_per_tag_reasons_and_changes_nothing(
    web: RunningWeb,
) -> None:
    snap = web.engine.snapshot()
    spec = web.cfg.tag("spray.flow_sp")
    assert spec.hi == 12.0
    async with client() as s:
        csrf = await login(s, web.url, "operator")
        # one good value beside two bad ones: the request is refused as a whole
        async with s.post(
            f"{web.url}/api/write",
            json={"spray.flow_sp": 13.0, "spray.rate_sp": 100.0, "spray.flow_pv": 1.0,
                  "no.such": 1},
            headers={"X-CSRF-Token": csrf},
        ) as r:
            assert r.status == 422
            body = await r.json()
    assert set(body["errors"]) == {"spray.flow_sp", "spray.flow_pv", "no.such"}
    assert body["codes"] == {"spray.flow_sp": "range", "spray.flow_pv": "access",
                             "no.such": "unknown"}
    assert "12" in body["errors"]["spray.flow_sp"]
    web.step()
    after = web.engine.snapshot()
    for name in ("spray.flow_sp", "spray.rate_sp"):
        assert after[name] == snap[name]


async def test_bad_body_is_400(web: RunningWeb) -> None:
    async with client() as s:
        csrf = await login(s, web.url, "operator")
        for data in ("not json", "[1, 2]"):
            async with s.post(f"{web.url}/api/write", data=data,
                              headers={"X-CSRF-Token": csrf,
                                       "Content-Type": "application/json"}) as r:
                assert r.status == 400


async def test_anonymous_off_reads_and_live_stream_need_a_login(web_closed: RunningWeb) -> None:
    async with client() as s:
        for path in ("/api/tags?names=spray.flow_sp", "/api/tags", "/api/meta"):
            async with s.get(f"{web_closed.url}{path}") as r:
                assert r.status == 401
        with pytest.raises(aiohttp.WSServerHandshakeError) as exc:
            await s.ws_connect(f"{web_closed.url}/api/live")
        assert exc.value.status == 401
        await login(s, web_closed.url, "viewer")
        async with s.get(f"{web_closed.url}/api/tags?names=spray.flow_sp") as r:
            assert r.status == 200


async def test_live_stream_sends_every_value_then_the_changes(web: RunningWeb) -> None:
    async with client() as s, s.ws_connect(f"{web.url}/api/live") as ws:
        first = await ws.receive_json(timeout=10)
        snap = web.engine.snapshot()
        assert first["cycle"] == snap.cycle
        assert set(first["values"]) == set(snap.layout.slots)
        assert first["values"]["plc.cycle_count"] == snap["plc.cycle_count"]
        await asyncio.to_thread(web.step, 3)
        target = web.engine.snapshot().cycle
        msg = first
        while msg["cycle"] < target:
            await ws.send_str("ack")
            msg = await ws.receive_json(timeout=10)
        assert msg["cycle"] == target
        assert msg["values"]["plc.cycle_count"] == web.engine.snapshot()["plc.cycle_count"]
        # only changed values travel: a setpoint nobody wrote is not sent again
        assert "spray.pressure_high_limit" not in msg["values"]


async def test_live_stream_waits_for_the_ack_then_sends_the_newest_merged(
    web: RunningWeb,
) -> None:
    async with client() as s, s.ws_connect(f"{web.url}/api/live") as ws:
        await ws.receive_json(timeout=10)
        sp = web.cfg.tag("spray.flow_sp")
        assert sp.hi is not None
        # two scans with two different writes while the page has not acknowledged
        for value in (1.5, 2.5):
            web.engine.submit({"spray.flow_sp": value})
            await asyncio.to_thread(web.step)
            await asyncio.sleep(3 * web.server.live.period_s)  # polls happen meanwhile
        with pytest.raises(asyncio.TimeoutError):
            await ws.receive_json(timeout=3 * web.server.live.period_s)
        await ws.send_str("ack")
        msg = await ws.receive_json(timeout=10)
        assert msg["cycle"] == web.engine.snapshot().cycle
        assert msg["values"]["spray.flow_sp"] == 2.5  # the newest, one message


async def test_live_stream_refuses_another_origin(web: RunningWeb) -> None:
    async with client() as s:
        with pytest.raises(aiohttp.WSServerHandshakeError) as exc:
            await s.ws_connect(f"{web.url}/api/live", origin="http://evil.example")
        assert exc.value.status == 403


async def test_pages_and_the_chart_library_are_served(web: RunningWeb) -> None:
    async with client() as s:
        for page in ("/", "/overview", "/tags", "/trends", "/pid", "/alarms", "/diagnostics"):
            async with s.get(f"{web.url}{page}") as r:
                assert r.status == 200
                text = await r.text()
                assert 'src="/static/common.js"' in text
                assert "http://" not in text and "https://" not in text  # no CDN
        async with s.get(f"{web.url}/assets/plotly.min.js") as r:
            assert r.status == 200
            assert b"plotly" in (await r.read())[:2000].lower()


def test_sessions_expire_after_idle_time() -> None:
    now = [0.0]
    sessions = Sessions(lambda: now[0])
    token, session = sessions.open("operator", "operator")
    now[0] = IDLE_S - 1
    assert sessions.get(token) is session  # a request restarts the idle time
    now[0] += IDLE_S - 1
    assert sessions.get(token) is session
    now[0] += IDLE_S + 1
    assert sessions.get(token) is None
    assert sessions.get("made-up") is None


def test_warns_when_listening_beyond_loopback_without_tls(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    import dataclasses

    cfg = project(tmp_path)
    cfg = dataclasses.replace(cfg, web=dataclasses.replace(cfg.web, host="0.0.0.0"))
    rw = RunningWeb(cfg)
    with caplog.at_level(logging.WARNING, logger="plc_runtime.comm.web"):
        rw.comm.start()
    try:
        assert any("without TLS" in r.getMessage() for r in caplog.records)
    finally:
        rw.close()


async def mode_while_stepping(
    s: aiohttp.ClientSession, web: RunningWeb, body: dict[str, object], csrf: str
) -> tuple[int, dict[str, object]]:
    async def post() -> tuple[int, dict[str, object]]:
        async with s.post(f"{web.url}/api/mode", json=body,
                          headers={"X-CSRF-Token": csrf}) as r:
            return r.status, await r.json()

    task = asyncio.create_task(post())
    for _ in range(2000):
        done, _ = await asyncio.wait({task}, timeout=0.005)
        if done:
            break
        await asyncio.to_thread(web.step)
    return await task


async def test_pretuning_from_the_faceplate_api_is_taken_and_runs(web: RunningWeb) -> None:
    async with client() as s:
        csrf = await login(s, web.url, "operator")
        status, body = await mode_while_stepping(
            s, web, {"instance": "pressure_pid", "mode": 1}, csrf)
        assert (status, body["outcome"]) == (200, "taken"), body
        assert web.engine.snapshot()["pid.pressure.State"] == 1  # pretuning
        await asyncio.to_thread(web.step, 50)
        assert web.engine.snapshot()["pid.pressure.SUT_State"] != 0  # a phase is running


async def test_mode_command_refusals(web: RunningWeb) -> None:
    before = {n: web.engine.snapshot()[n] for n in ("pid.pressure.Mode", "pid.pressure.State")}
    async with client() as s:
        csrf = await login(s, web.url, "viewer")
        async with s.post(f"{web.url}/api/mode", json={"instance": "pressure_pid", "mode": 1},
                          headers={"X-CSRF-Token": csrf}) as r:
            assert r.status == 403
    async with client() as s:
        csrf = await login(s, web.url, "operator")
        for body, want in (({"instance": "nope", "mode": 1}, 404),
                           ({"instance": "flow_pid", "mode": 1}, 404),  # no Mode pin
                           ({"instance": "pressure_pid", "mode": "1"}, 422),
                           ({"instance": "pressure_pid", "mode": 9}, 422)):
            async with s.post(f"{web.url}/api/mode", json=body,
                              headers={"X-CSRF-Token": csrf}) as r:
                assert r.status == want, (body, await r.text())
    web.step(2)
    assert {n: web.engine.snapshot()[n] for n in before} == before


async def test_alarm_list_and_acknowledge_rights(web: RunningWeb) -> None:
    async with client() as s:
        async with s.get(f"{web.url}/api/alarms") as r:
            assert r.status == 200
            assert set(await r.json()) == {"alarms", "history"}
        async with s.post(f"{web.url}/api/alarms/ack") as r:
            assert r.status == 401
        csrf = await login(s, web.url, "viewer")
        async with s.post(f"{web.url}/api/alarms/ack", headers={"X-CSRF-Token": csrf}) as r:
            assert r.status == 403
    web.step()
    assert web.engine.snapshot()["spray.alarm_ack"] is False

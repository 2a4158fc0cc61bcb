"""The web HMI server: an aiohttp ``web.Application`` with an explicit setup and cleanup.

``WebServer(config, gateway)`` serves the pages (``static/``), the JSON API (``api``), the
live stream ``GET /api/live`` (a WebSocket, ``live``) and the chart library's own file from
its package (``/assets/plotly.min.js`` from the ``plotly`` wheel: nothing from a CDN,
nothing copied into this repository). It listens on ``comm.web.host:port`` (127.0.0.1:8080
by default), with TLS when ``comm.web.certificate`` and ``private_key`` are given, and
warns when it listens beyond this machine without TLS.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import logging
import ssl
from importlib import resources
from pathlib import Path

from aiohttp import WSMsgType, web

from ...project.loader import PlcConfig
from .. import Gateway
from ..access import READ, Logins
from .api import WebApi
from .live import Broadcaster, LiveClient
from .sessions import Sessions

__all__ = ["PAGES", "WebServer"]

log = logging.getLogger("plc_runtime.comm.web")

STATIC = Path(__file__).with_name("static")
PAGES = ("overview", "tags", "trends", "pid", "alarms", "diagnostics")


def plotly_js() -> Path:
    """plotly.min.js as the installed plotly package ships it."""
    return Path(str(resources.files("plotly") / "package_data" / "plotly.min.js"))


class WebServer:
    name = "web"

    def __init__(self, config: PlcConfig, gateway: Gateway, period_s: float = 0.05) -> None:
        self.config = config
        self.gateway = gateway
        self.settings = config.web
        self.live = Broadcaster(gateway.snapshot, gateway.layout, period_s)
        self.sessions = Sessions()
        self.logins = Logins(config.opcua.users, door="web", logger=log)
        tls = self.settings.certificate is not None
        self.api = WebApi(config, gateway, self.live, self.logins, self.sessions, tls)
        self.port = 0
        self._runner: web.AppRunner | None = None
        self._sockets: set[web.WebSocketResponse] = set()

    @property
    def url(self) -> str:
        scheme = "https" if self.settings.certificate else "http"
        host = self.settings.host
        host = f"[{host}]" if ":" in host else host
        return f"{scheme}://{host}:{self.port}/"

    def app(self) -> web.Application:
        app = web.Application(client_max_size=64 * 1024)
        app.add_routes(self.api.routes())
        app.add_routes([
            web.get("/api/live", self.live_socket),
            web.get("/", self.page),
            *[web.get(f"/{p}", self.page) for p in PAGES],
            web.get("/assets/plotly.min.js", self.plotly),
            web.get("/favicon.ico", _no_content),
            web.static("/static", STATIC),
        ])
        app.on_response_prepare.append(_security_headers)
        return app

    async def start(self) -> None:
        st = self.settings
        context = None
        if st.certificate is not None and st.private_key is not None:
            context = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
            context.load_cert_chain(st.certificate, st.private_key)
        elif not _is_loopback(st.host):
            log.warning(
                "web HMI: listening on %s without TLS: passwords and session cookies cross "
                "the network in plain text; set comm.web.certificate and private_key",
                st.host,
            )
        runner = web.AppRunner(self.app(), handle_signals=False, access_log=None)
        await runner.setup()
        try:
            site = web.TCPSite(runner, st.host, st.port, ssl_context=context)
            await site.start()
        except BaseException:
            await runner.cleanup()
            raise
        self._runner = runner
        server = site._server
        assert server is not None
        self.port = server.sockets[0].getsockname()[1]  # type: ignore[attr-defined]
        self.live.start()
        log.info("web HMI on %s (anonymous: %s; %d user(s))", self.url,
                 self.config.opcua.anonymous, len(self.config.opcua.users))

    async def stop(self) -> None:
        await self.live.stop()
        for ws in list(self._sockets):
            with contextlib.suppress(Exception):
                await ws.close()
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    # --- handlers ---

    async def page(self, request: web.Request) -> web.FileResponse:
        name = request.path.strip("/") or "overview"
        return web.FileResponse(STATIC / f"{name}.html")

    async def plotly(self, _request: web.Request) -> web.FileResponse:
        return web.FileResponse(plotly_js(), headers={"Cache-Control": "max-age=86400"})

    async def live_socket(self, request: web.Request) -> web.StreamResponse:
        if READ not in self.api.read_rights(request):
            raise web.HTTPUnauthorized(text="log in first (anonymous access is off)")
        origin = request.headers.get("Origin")
        if origin is not None and origin.split("://", 1)[-1] != request.host:
            raise web.HTTPForbidden(text="the live stream is for this server's own pages")
        ws = web.WebSocketResponse(heartbeat=20.0)
        await ws.prepare(request)
        self._sockets.add(ws)
        client = LiveClient(ws.send_json)
        self.live.join(client)
        pump = asyncio.create_task(client.pump())
        try:
            async for msg in ws:  # the page acknowledges each message it has shown
                if msg.type == WSMsgType.ERROR:
                    break
                if msg.type == WSMsgType.TEXT and msg.data == "ack":
                    client.acked.set()
        finally:
            self.live.leave(client)
            pump.cancel()
            with contextlib.suppress(asyncio.CancelledError, ConnectionError, RuntimeError):
                await pump
            self._sockets.discard(ws)
        return ws


async def _no_content(_request: web.Request) -> web.Response:
    return web.Response(status=204)


async def _security_headers(_request: web.Request, response: web.StreamResponse) -> None:
    response.headers.setdefault("X-Content-Type-Options", "nosniff")
    response.headers.setdefault("X-Frame-Options", "DENY")
    response.headers.setdefault("Referrer-Policy", "same-origin")
    response.headers.setdefault(
        "Content-Security-Policy",
        "default-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:",
    )


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False

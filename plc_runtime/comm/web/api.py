"""The JSON API: the one source that the pages and outside tools (and the tests) use.

* ``GET /api/tags?names=a,b`` -> ``{"a": value, "b": value}`` from the latest snapshot (all
  tags without ``names``); an unknown name is 404 naming it.
* ``GET /api/meta`` -> the tag table (name, type, unit, range, access, description), the
  function-block instances and who is logged in.
* ``POST /api/login`` ``{"user", "password"}`` -> sets the session cookie (HttpOnly,
  SameSite=Strict) and answers ``{"csrf": TOKEN, "user", "role"}``; 401 for a wrong or
  throttled login. ``POST /api/logout`` ends the session. ``GET /api/session`` tells who is
  logged in (and the session's CSRF token, to a same-origin page only: no CORS here).
* ``POST /api/write`` ``{"name": value, ...}`` with ``X-CSRF-Token``: 200 ``{"ok": true}``
  once the engine has latched it (``comm.ack.WriteDoor``: a read after the answer sees it);
  401 not logged in; 403 a role that may not write these tags, or a missing or wrong
  token; 422 ``{"errors": {"name": "reason"}, "codes": {"name": "range"}}`` for a refused
  request (nothing is changed); 503 the same body when the engine cannot take it now
  (busy, offline, or not latched within ``comm.write_timeout_ms``: cancelled, never applied
  later). 400 for a body that is not a JSON object.

Users, roles and login throttling are the OPC UA ones (``comm.opcua.users``, ``anonymous``):
anonymous may read unless ``anonymous: off``, and never write.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from typing import Any

from aiohttp import web

from ...image.tags import WriteRejected
from ...project.loader import PlcConfig
from .. import Gateway
from ..access import CALL, READ, WRITE, WRITE_SYSTEM, Logins
from ..ack import WriteDoor
from ..mode_command import ModeCommander
from .alarms import AlarmLog
from .live import Broadcaster, encode
from .sessions import ANONYMOUS, ANONYMOUS_RIGHTS, Session, Sessions

__all__ = ["COOKIE", "WebApi"]

log = logging.getLogger("plc_runtime.comm.web")

COOKIE = "plc_session"
CSRF_HEADER = "X-CSRF-Token"
ENGINE_REASONS = frozenset({"busy", "offline", "timeout"})  # 503: try again, not a bad value


class WebApi:
    def __init__(self, config: PlcConfig, gateway: Gateway, live: Broadcaster,
                 logins: Logins, sessions: Sessions, secure_cookie: bool) -> None:
        self.config = config
        self.gateway = gateway
        self.live = live
        self.logins = logins
        self.sessions = sessions
        self.secure_cookie = secure_cookie
        self.anonymous = config.opcua.anonymous
        self._login_lock = asyncio.Lock()  # the throttle's bookkeeping is not thread-safe
        self.specs = {t.name: t for t in config.tags}
        self.door = WriteDoor(gateway, config.write_timeout_ms / 1000.0)
        self.modes = ModeCommander(
            self.door, {p: t.name for t in config.tasks for p in t.programs}
        )
        self.instances = {i.name: i for i in config.instances}
        self.alarms = AlarmLog(config.tags)
        live.listeners.append(lambda snap, values: self.alarms.update(values, snap.wall_time))
        # the program's acknowledge input, when the project has one (the default one does)
        self.ack_tag = "spray.alarm_ack" if "spray.alarm_ack" in self.specs else None

    def routes(self) -> list[web.RouteDef]:
        return [
            web.get("/api/tags", self.get_tags),
            web.get("/api/meta", self.get_meta),
            web.get("/api/session", self.get_session),
            web.post("/api/login", self.login),
            web.post("/api/logout", self.logout),
            web.post("/api/write", self.write),
            web.post("/api/mode", self.mode),
            web.get("/api/alarms", self.get_alarms),
            web.post("/api/alarms/ack", self.ack_alarms),
        ]

    # --- who is asking ---

    def session_of(self, request: web.Request) -> Session | None:
        return self.sessions.get(request.cookies.get(COOKIE))

    def read_rights(self, request: web.Request) -> frozenset[str]:
        """The rights of the request's session; anonymous rights if none (or nothing)."""
        session = self.session_of(request)
        if session is not None:
            return session.rights
        return ANONYMOUS_RIGHTS if self.anonymous == "read" else frozenset()

    def require_read(self, request: web.Request) -> None:
        if READ not in self.read_rights(request):
            raise _error(web.HTTPUnauthorized, "log in first (anonymous access is off)")

    # --- handlers ---

    async def get_tags(self, request: web.Request) -> web.Response:
        self.require_read(request)
        snap = self.gateway.snapshot()
        values = encode(snap.layout, snap)
        names_arg = request.query.get("names")
        if names_arg is None:
            return web.json_response(values)
        names = [n for n in (s.strip() for s in names_arg.split(",")) if n]
        unknown = [n for n in names if n not in values]
        if unknown:
            raise _error(web.HTTPNotFound, "no tag named " + ", ".join(f"'{n}'" for n in unknown))
        return web.json_response({n: values[n] for n in names})

    async def get_meta(self, request: web.Request) -> web.Response:
        self.require_read(request)
        tags = [
            {"name": t.name, "type": str(t.type), "unit": t.unit, "lo": t.lo, "hi": t.hi,
             "access": t.access, "system": t.system, "description": t.description}
            for t in self.config.tags
        ]
        instances = [
            {"name": i.name, "type": i.type, "description": i.description,
             "pins": dict(i.pins)}
            for i in self.config.instances
        ]
        return web.json_response({"project": self.config.project.name, "tags": tags,
                                  "instances": instances, "anonymous": self.anonymous})

    async def get_session(self, request: web.Request) -> web.Response:
        session = self.session_of(request)
        if session is None:
            return web.json_response({"user": None, "role": ANONYMOUS,
                                      "may_read": READ in self.read_rights(request)})
        return web.json_response({"user": session.user, "role": session.role,
                                  "csrf": session.csrf, "may_read": True})

    async def login(self, request: web.Request) -> web.Response:
        body = await _json_object(request)
        user, password = body.get("user"), body.get("password")
        if not isinstance(user, str) or not isinstance(password, str) or not user:
            raise _error(web.HTTPBadRequest, 'send {"user": NAME, "password": PASSWORD}')
        async with self._login_lock:  # scrypt off the loop, one login at a time
            role = await asyncio.to_thread(self.logins.check, user, password)
        if role is None:
            raise _error(web.HTTPUnauthorized, "wrong user name or password (or too many "
                         "failed logins: wait and try again)")
        self.sessions.close(request.cookies.get(COOKIE))
        token, session = self.sessions.open(user, role)
        resp = web.json_response({"csrf": session.csrf, "user": user, "role": role})
        resp.set_cookie(COOKIE, token, httponly=True, samesite="Strict", path="/",
                        secure=self.secure_cookie)
        return resp

    async def logout(self, request: web.Request) -> web.Response:
        session = self.session_of(request)
        if session is not None and not session.csrf_ok(request.headers.get(CSRF_HEADER)):
            raise _error(web.HTTPForbidden, f"missing or wrong {CSRF_HEADER}")
        self.sessions.close(request.cookies.get(COOKIE))
        resp = web.json_response({"ok": True})
        resp.del_cookie(COOKIE, path="/")
        return resp

    async def write(self, request: web.Request) -> web.Response:
        session = self.session_of(request)
        if session is None:
            raise _error(web.HTTPUnauthorized, "log in to write")
        if not session.csrf_ok(request.headers.get(CSRF_HEADER)):
            raise _error(web.HTTPForbidden, f"missing or wrong {CSRF_HEADER} header")
        body = await _json_object(request)
        denied = {name: f"the {session.role} role may not write '{name}'"
                  for name in body if not self.may_write(session.rights, name)}
        if denied or WRITE not in session.rights:
            log.info("web write by %s (%s) refused: role may not write %s",
                     session.user, session.role, ", ".join(denied) or "any tag")
            raise _error(web.HTTPForbidden, f"the {session.role} role may not write this",
                         errors=denied)
        try:
            await self.write_door(body)
        except WriteRejected as exc:
            status = 503 if all(r in ENGINE_REASONS for r, _m in exc.errors.values()) else 422
            log.info("web write by %s refused, nothing changed: %s", session.user, exc)
            return web.json_response(
                {"ok": False, "errors": {n: m for n, (_r, m) in exc.errors.items()},
                 "codes": {n: r for n, (r, _m) in exc.errors.items()}},
                status=status,
            )
        log.info("web write by %s: %s", session.user, body)
        return web.json_response({"ok": True})

    async def mode(self, request: web.Request) -> web.Response:
        """``{"instance", "mode"}``: a PIDCompact mode command (0 inactive, 1 pretuning,
        2 fine tuning, 3 automatic, 4 manual), answered by its outcome in the block
        (``comm.mode_command``): 200 taken; 409 not taken (``outcome``: not_running,
        locked, refused; nothing is left behind); 503 timeout; 422 a bad mode."""
        session = self.session_of(request)
        if session is None:
            raise _error(web.HTTPUnauthorized, "log in to command a controller")
        if not session.csrf_ok(request.headers.get(CSRF_HEADER)):
            raise _error(web.HTTPForbidden, f"missing or wrong {CSRF_HEADER} header")
        if CALL not in session.rights:
            raise _error(web.HTTPForbidden, f"the {session.role} role may not command a "
                         "controller")
        body = await _json_object(request)
        inst = self.instances.get(str(body.get("instance")))
        mode = body.get("mode")
        if inst is None:
            raise _error(web.HTTPNotFound, f"no function-block instance named "
                         f"'{body.get('instance')}'")
        if not self.modes.supported(inst):
            raise _error(web.HTTPNotFound, f"'{inst.name}' takes no mode commands (it has no "
                         "Mode and ModeActivate pins)")
        if isinstance(mode, bool) or not isinstance(mode, int):
            raise _error(web.HTTPUnprocessableEntity, "mode must be an integer 0..4")
        try:
            result = await self.modes.run(inst, mode, source="web")
        except WriteRejected as exc:
            status = 503 if all(r in ENGINE_REASONS for r, _m in exc.errors.values()) else 422
            return web.json_response(
                {"ok": False, "outcome": "rejected",
                 "error": "; ".join(m for _r, m in exc.errors.values())}, status=status)
        log.info("web mode command %s(%d) by %s: %s %s", inst.name, mode, session.user,
                 result.outcome, result.reason)
        status = 200 if result.taken else 503 if result.outcome == "timeout" else 409
        return web.json_response({"ok": result.taken, "outcome": result.outcome,
                                  "error": result.reason}, status=status)

    async def get_alarms(self, request: web.Request) -> web.Response:
        self.require_read(request)
        return web.json_response(self.alarms.view())

    async def ack_alarms(self, request: web.Request) -> web.Response:
        """Acknowledge every unacknowledged alarm (operator or engineer), and write the
        program's acknowledge input so that it releases latched alarms whose cause is gone."""
        session = self.session_of(request)
        if session is None:
            raise _error(web.HTTPUnauthorized, "log in to acknowledge alarms")
        if not session.csrf_ok(request.headers.get(CSRF_HEADER)):
            raise _error(web.HTTPForbidden, f"missing or wrong {CSRF_HEADER} header")
        if WRITE not in session.rights:
            raise _error(web.HTTPForbidden, f"the {session.role} role may not acknowledge")
        if self.ack_tag is not None:
            try:
                await self.write_door({self.ack_tag: True})
            except WriteRejected as exc:
                return web.json_response({"ok": False, "error": str(exc)}, status=503)
        names = self.alarms.acknowledge(session.user, time.time())
        log.info("web: alarms acknowledged by %s: %s", session.user, ", ".join(names) or "none")
        return web.json_response({"ok": True, "acknowledged": names})

    def may_write(self, rights: frozenset[str], name: str) -> bool:
        """Whether the role may write ``name``. Unknown and read-only tags pass here: the
        door refuses them with their own reason (422), like a bad value."""
        spec = self.specs.get(name)
        if spec is None or not spec.writable:
            return True
        return (WRITE_SYSTEM if spec.system else WRITE) in rights

    async def write_door(self, writes: dict[str, Any]) -> None:
        """The one call to the write door: returns once the engine has latched the request
        (and published the snapshot that shows it); raises WriteRejected otherwise."""
        await self.door.write(writes, source="web")


def _error(cls: type[web.HTTPException], message: str, **extra: Any) -> web.HTTPException:
    return cls(text=json.dumps({"ok": False, "error": message, **extra}),
               content_type="application/json")


async def _json_object(request: web.Request) -> dict[str, Any]:
    try:
        body = await request.json()
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise _error(web.HTTPBadRequest, "the body is not JSON") from None
    if not isinstance(body, dict):
        raise _error(web.HTTPBadRequest, "the body must be a JSON object")
    return body

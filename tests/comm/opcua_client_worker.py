"""An asyncua client in a process of its own, driven by the OPC UA tests over a pipe.

A client and a server in one event loop (or one process, under pytest) hit asyncua timeouts
(opcua-asyncio #1603), and the runtime never shares a process with its clients either. The
test side (``ClientProcess``) sends ``(command, args)``; the worker runs the command on its
own loop and answers plain Python values, or the error's status code name.
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing as mp
import random
import sys
import traceback
from datetime import datetime
from pathlib import Path
from typing import Any

from asyncua import Client, ua
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256


class ClientError(RuntimeError):
    """An error the worker reported; ``status`` is the OPC UA status name when there is one."""

    def __init__(self, kind: str, message: str, status: str | None) -> None:
        super().__init__(f"{kind}: {message}")
        self.kind = kind
        self.status = status


class ClientProcess:
    """The test side: ``proc.run("read", "ns=2;s=x")`` -> the worker's answer."""

    def __init__(self) -> None:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_main, args=(child,), daemon=True, name="opcua-client")
        self.proc.start()
        child.close()

    def run(self, command: str, *args: Any, timeout: float = 20.0) -> Any:
        self._conn.send((command, args))
        if not self._conn.poll(timeout):
            raise TimeoutError(f"the client process did not answer '{command}' in {timeout} s")
        status, *payload = self._conn.recv()
        if status == "ok":
            return payload[0]
        raise ClientError(*payload)

    def close(self) -> None:
        if self.proc.is_alive():
            with contextlib.suppress(BrokenPipeError, OSError):
                self._conn.send(None)
            self.proc.join(10)
            if self.proc.is_alive():
                self.proc.terminate()  # our own child, by its handle
                self.proc.join(5)
        self._conn.close()


# --- the worker side --------------------------------------------------------------------


class _Handler:
    def __init__(self) -> None:
        self.changes: list[tuple[str, Any, str, str | None]] = []
        self.event = asyncio.Event()

    def datachange_notification(self, node: Any, val: Any, data: Any) -> None:
        dv = data.monitored_item.Value
        src = dv.SourceTimestamp.isoformat() if dv.SourceTimestamp else None
        self.changes.append((node.nodeid.to_string(), val, dv.StatusCode.name, src))
        self.event.set()


class _State:
    def __init__(self) -> None:
        self.client: Client | None = None
        self.handler = _Handler()
        self.sub: Any = None

    @property
    def c(self) -> Client:
        if self.client is None:
            raise RuntimeError("not connected")
        return self.client


def _node(st: _State, nodeid: str) -> Any:
    return st.c.get_node(nodeid)


async def connect(
    st: _State,
    url: str,
    user: str | None = None,
    password: str | None = None,
    secure_dir: str | None = None,
) -> list[tuple[str, str]]:
    """Connect (secure when ``secure_dir`` is given: a client certificate is made there)."""
    await disconnect(st)
    client = Client(url, timeout=10)
    if user is not None:
        client.set_user(user)
        client.set_password(password or "")
    if secure_dir is not None:
        from asyncua.crypto.cert_gen import setup_self_signed_certificate
        from cryptography.x509.oid import ExtendedKeyUsageOID

        folder = Path(secure_dir)
        folder.mkdir(parents=True, exist_ok=True)
        cert, key = folder / "client_cert.der", folder / "client_key.pem"
        uri = "urn:plc-runtime:test-client"
        await setup_self_signed_certificate(
            key,
            cert,
            uri,
            "localhost",
            [ExtendedKeyUsageOID.CLIENT_AUTH],
            {"organizationName": "t"},
        )
        client.application_uri = uri
        await client.set_security(
            SecurityPolicyBasic256Sha256,
            str(cert),
            str(key),
            mode=ua.MessageSecurityMode.SignAndEncrypt,
        )
    await client.connect()
    st.client = client
    eps = await client.get_endpoints()
    return [(e.SecurityPolicyUri.rsplit("#", 1)[-1], e.SecurityMode.name) for e in eps]


async def disconnect(st: _State) -> None:
    if st.client is not None:
        client, st.client, st.sub = st.client, None, None
        with contextlib.suppress(Exception):
            await client.disconnect()


async def endpoints(st: _State, url: str) -> list[tuple[str, str, list[str]]]:
    client = Client(url, timeout=10)
    eps = await client.connect_and_get_server_endpoints()
    return [
        (
            e.SecurityPolicyUri.rsplit("#", 1)[-1],
            e.SecurityMode.name,
            [t.TokenType.name for t in e.UserIdentityTokens],
        )
        for e in eps
    ]


async def namespace_index(st: _State, uri: str) -> int:
    return int(await st.c.get_namespace_index(uri))


async def browse(st: _State, nodeid: str) -> list[tuple[str, str, str]]:
    """(browse name, node id, node class) of the children of ``nodeid``."""
    out = []
    for ch in await _node(st, nodeid).get_children():
        bn = await ch.read_browse_name()
        out.append((bn.Name, ch.nodeid.to_string(), (await ch.read_node_class()).name))
    return out


async def translate(st: _State, path: list[str]) -> str:
    """The node id at a browse path (``["0:Objects", "2:PLC", ...]``) from the root."""
    node = await st.c.nodes.root.get_child(path)
    return str(node.nodeid.to_string())


async def attributes(st: _State, nodeid: str) -> dict[str, Any]:
    n = _node(st, nodeid)
    out: dict[str, Any] = {
        "browse_name": (await n.read_browse_name()).Name,
        "display_name": (await n.read_display_name()).Text,
        "description": (await n.read_description()).Text,
        "node_class": (await n.read_node_class()).name,
    }
    if out["node_class"] == "Variable":
        out["data_type"] = (await n.read_data_type()).Identifier
        out["access_level"] = (await n.read_attribute(ua.AttributeIds.AccessLevel)).Value.Value
        out["user_access_level"] = (
            await n.read_attribute(ua.AttributeIds.UserAccessLevel)
        ).Value.Value
        out["historizing"] = (await n.read_attribute(ua.AttributeIds.Historizing)).Value.Value
        out["value_rank"] = await n.read_value_rank()
        td = await n.read_type_definition()
        out["type_definition"] = td.Identifier if td is not None else None
    return out


async def user_executable(st: _State, nodeid: str) -> bool:
    dv = await _node(st, nodeid).read_attribute(ua.AttributeIds.UserExecutable)
    return bool(dv.Value.Value)


async def add_folder(st: _State, parent: str, name: str) -> str:
    node = await _node(st, parent).add_folder(ua.NodeId(name, 2), name)
    return str(node.nodeid.to_string())


async def read(st: _State, nodeid: str) -> tuple[Any, str, str | None, str]:
    """(value, status name, source timestamp ISO, variant type name)."""
    dv = await _node(st, nodeid).read_data_value(raise_on_bad_status=False)
    src = dv.SourceTimestamp.isoformat() if dv.SourceTimestamp else None
    value = dv.Value.Value if dv.Value is not None else None
    if isinstance(value, ua.Range):
        value = (value.Low, value.High)
    elif isinstance(value, ua.EUInformation):
        value = (value.NamespaceUri, value.UnitId, value.DisplayName.Text, value.Description.Text)
    vt = dv.Value.VariantType.name if dv.Value is not None else "Null"
    return value, dv.StatusCode.name, src, vt


async def write(st: _State, items: list[tuple[str, Any, str]]) -> list[str]:
    """Write ``(nodeid, value, VariantType name)`` items in ONE Write request."""
    nodes = [_node(st, nid).nodeid for nid, _v, _t in items]
    values = [ua.DataValue(ua.Variant(v, getattr(ua.VariantType, t))) for _n, v, t in items]
    results = await st.c.uaclient.write_attributes(nodes, values, ua.AttributeIds.Value)
    return [r.name for r in results]


async def write_attribute(st: _State, nodeid: str, attr: str, value: Any, vtype: str) -> str:
    node = _node(st, nodeid).nodeid
    dv = ua.DataValue(ua.Variant(value, getattr(ua.VariantType, vtype)))
    res = await st.c.uaclient.write_attributes([node], [dv], getattr(ua.AttributeIds, attr))
    return str(res[0].name)


async def call(
    st: _State, obj: str, method: str, args: list[tuple[Any, str]]
) -> tuple[str, list[str]]:
    """(status name, input argument result names) of one method call."""
    req = ua.CallMethodRequest()
    req.ObjectId = _node(st, obj).nodeid
    req.MethodId = _node(st, method).nodeid
    req.InputArguments = [ua.Variant(v, getattr(ua.VariantType, t)) for v, t in args]
    res = (await st.c.uaclient.call([req]))[0]
    return res.StatusCode.name, [s.name for s in res.InputArgumentResults]


async def mode_calls(
    st: _State,
    obj: str,
    method: str,
    modes: list[int],
    max_delay_s: float,
    seed: int,
    state: str | None = None,
) -> list[str]:
    """SetMode(m) for each of ``modes``, one after the other, each after a random pause of
    up to ``max_delay_s``; the status names, in order. With ``state`` (a node id), after a
    Good the State node is read until it shows m (for up to 0.5 s): "Good, State m" or
    "Good, State never m"."""
    rng = random.Random(seed)
    obj_id, method_id = _node(st, obj).nodeid, _node(st, method).nodeid
    loop = asyncio.get_running_loop()
    out = []
    for m in modes:
        await asyncio.sleep(rng.uniform(0.0, max_delay_s))
        req = ua.CallMethodRequest(
            ObjectId=obj_id, MethodId=method_id,
            InputArguments=[ua.Variant(m, ua.VariantType.Int32)],
        )
        name = (await st.c.uaclient.call([req]))[0].StatusCode.name
        if state is not None and name == "Good":
            end = loop.time() + 0.5
            while await _node(st, state).read_value() != m and loop.time() < end:
                await asyncio.sleep(0.005)
            seen = await _node(st, state).read_value() == m
            name = f"Good, State {m}" if seen else f"Good, State never {m}"
        out.append(name)
    return out


async def input_arguments(st: _State, method: str) -> list[tuple[str, int, int]]:
    for ch in await _node(st, method).get_properties():
        if (await ch.read_browse_name()).Name == "InputArguments":
            return [(a.Name, a.DataType.Identifier, a.ValueRank) for a in await ch.read_value()]
    return []


async def subscribe(st: _State, nodeids: list[str], interval_ms: float = 20) -> int:
    st.handler = _Handler()
    st.sub = await st.c.create_subscription(interval_ms, st.handler)
    handles = await st.sub.subscribe_data_change([_node(st, n) for n in nodeids])
    return len(handles)


async def changes(
    st: _State, nodeid: str, value: Any = None, timeout: float = 5.0
) -> list[tuple[str, Any, str, str | None]]:
    """Wait until a notification for ``nodeid`` (with ``value``, if given) arrived."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout

    def seen() -> bool:
        return any(c[0] == nodeid and (value is None or c[1] == value) for c in st.handler.changes)

    while not seen() and loop.time() < end:
        st.handler.event.clear()
        try:
            await asyncio.wait_for(st.handler.event.wait(), max(0.0, end - loop.time()))
        except TimeoutError:
            break
    return list(st.handler.changes)


async def history(
    st: _State, nodeid: str, start: str | None, end: str | None, n: int = 0
) -> list[tuple[Any, str, str | None]]:
    s = datetime.fromisoformat(start) if start else None
    e = datetime.fromisoformat(end) if end else None
    values = await _node(st, nodeid).read_raw_history(s, e, n)
    return [
        (
            dv.Value.Value if dv.Value is not None else None,
            dv.StatusCode.name,
            dv.SourceTimestamp.isoformat() if dv.SourceTimestamp else None,
        )
        for dv in values
    ]


def _when(text: str | None) -> datetime:
    return datetime.fromisoformat(text) if text else ua.get_win_epoch()


async def history_pages(
    st: _State,
    nodeids: list[str],
    start: str | None,
    end: str | None,
    n: int,
    points: list[str | None] | None = None,
    release: bool = False,
) -> list[tuple[str, list[tuple[Any, str, str | None]], str | None]]:
    """ONE raw HistoryRead request for ``nodeids`` (each with its continuation point, hex):
    per node (status name, [(value, status name, source timestamp ISO)], next point hex)."""
    details = ua.ReadRawModifiedDetails()
    details.IsReadModified = False
    details.StartTime, details.EndTime = _when(start), _when(end)
    details.NumValuesPerNode = n
    details.ReturnBounds = False
    params = ua.HistoryReadParameters()
    params.HistoryReadDetails = details
    params.TimestampsToReturn = ua.TimestampsToReturn.Both
    params.ReleaseContinuationPoints = release
    for i, nid in enumerate(nodeids):
        rv = ua.HistoryReadValueId()
        rv.NodeId = _node(st, nid).nodeid
        cp = points[i] if points else None
        rv.ContinuationPoint = bytes.fromhex(cp) if cp else None
        params.NodesToRead.append(rv)
    out = []
    for res in await st.c.uaclient.history_read(params):
        data = getattr(res.HistoryData, "DataValues", None)  # an empty ExtensionObject if Bad
        rows = [
            (
                dv.Value.Value if dv.Value is not None else None,
                dv.StatusCode.name,
                dv.SourceTimestamp.isoformat() if dv.SourceTimestamp else None,
            )
            for dv in data or []
        ]
        cont = res.ContinuationPoint.hex() if res.ContinuationPoint else None
        out.append((res.StatusCode.name, rows, cont))
    return out


COMMANDS = {
    f.__name__: f
    for f in (
        connect,
        disconnect,
        endpoints,
        namespace_index,
        browse,
        translate,
        attributes,
        read,
        user_executable,
        add_folder,
        write,
        write_attribute,
        call,
        mode_calls,
        input_arguments,
        subscribe,
        changes,
        history,
        history_pages,
    )
}


def _main(conn: Any) -> None:
    loop = asyncio.new_event_loop()
    st = _State()
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            break
        if msg is None:
            break
        name, args = msg
        try:
            result = loop.run_until_complete(COMMANDS[name](st, *args))
            conn.send(("ok", result))
        except Exception as exc:
            code = getattr(exc, "code", None)
            status = ua.StatusCode(code).name if isinstance(code, int) else None
            detail = "".join(traceback.format_exception_only(exc)).strip()
            print(traceback.format_exc(), file=sys.stderr)
            conn.send(("err", type(exc).__name__, detail, status))
    loop.run_until_complete(disconnect(st))
    loop.close()

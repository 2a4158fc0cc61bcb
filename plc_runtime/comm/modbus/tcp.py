"""The pymodbus TCP server with what pymodbus 3.16 lacks: a request gate, a connection
limit, an idle timeout, and spec-conformant quantity and FC5 value checks.

* **Gate**: every decoded request goes through ``gate(pdu)`` before pymodbus touches its
  datastore; a non-None result is sent back as that Modbus exception code. The gate sees
  the whole request (pymodbus' datastore hook only sees the 16-bit words a coil read
  touches, not how many coils were asked for).
* **Quantities**: pymodbus refuses an over-long read (e.g. FC3 of 126 registers) while
  decoding and answers exception 01 with function code 0x80, which clients cannot match to
  their request. The request classes here decode any quantity and leave the check to the
  gate, which answers 03 ILLEGAL DATA VALUE as the spec asks.
* **FC3/FC4 responses** are encoded with one ``struct.pack`` call instead of one per
  register (a third of the server's time for a 125-register read).
* **FC5**: pymodbus turns any value other than 0 into ON; the spec allows only 0xFF00 and
  0x0000. The FC5 class keeps the raw value so the gate can answer 03.
* **Framing** is done here, not by pymodbus (whose framer waits forever on a bad protocol id,
  resynchronises in the middle of a frame after a zero length, silently drops its buffer
  past 516 bytes, and loses pipelined requests because sending a response clears its
  receive buffer). A frame is the 7-byte MBAP header and ``length - 1`` PDU bytes; a header
  with a protocol id other than 0 or a length outside 2..262 cannot be resynchronised on a
  byte stream, so the connection is closed (after answering what came before it). (The
  spec's longest PDU is 253 bytes; up to 261 are framed so that a self-consistent FC15/16
  that is too long gets its 03 answer.) Every complete frame that arrives is handled, in
  order, one at a time.
* **Function codes the server does not serve** (all but 1-6, 15 and 16; 0 and 0x80 up too):
  answered FC | 0x80 with exception 01 whatever follows (pymodbus answers 0x80 01 to a
  frame it cannot decode, which no client can match to its request).
* **PDU length**: a PDU whose length does not match its function code (FC1-6: 5 bytes;
  FC15/16: 6 + byte count, and the byte count must match the quantity) is answered 03, as
  the spec asks for "the implied length is incorrect", instead of decoding the part that
  is there or ignoring what is extra.
* **Connections**: past ``max_connections`` a new connection is closed as soon as it is
  accepted; a connection that completes no request for ``idle_timeout_s`` is closed (a
  partial frame, or one byte now and then, does not keep it open).
* **Back-pressure**: a connection stops being read while ``MAX_PENDING`` of its requests
  wait for their answers or while its client does not read them (asyncio's write buffer
  past its high-water mark), and resumes after; so a client that pipelines hundreds of
  requests gets every answer. The kernel's send buffer of each connection is fixed at
  ``SEND_BUFFER`` bytes (Linux would otherwise let it grow to ``net.ipv4.tcp_wmem``'s
  maximum, megabytes of answers nobody reads, before asyncio's buffer fills).
* **Stalled readers**: a connection that owes its client answers and has delivered none of
  them for ``idle_timeout_s`` is aborted (not closed, which would wait for the client to take
  them), however often it sends requests; so clients that never read cannot hold every
  connection slot. Delivered means acknowledged by the client's TCP (Linux ``SIOCOUTQ``).

These hook into documented extension points (``custom_pdu``) and into pymodbus internals
(the connection handler, which takes over framing in ``data_received``); every internal is
reached through ``compat`` (the one seam, contract-tested), and the tests exercise each one
over TCP, so a pymodbus change that breaks them fails loudly.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import fcntl
import logging
import socket
import struct
import termios
import time
from collections.abc import Callable, Sequence
from typing import Any

from pymodbus.constants import ExcCodes
from pymodbus.pdu import ExceptionResponse, ModbusPDU
from pymodbus.pdu.bit_message import (
    ReadCoilsRequest,
    ReadDiscreteInputsRequest,
    WriteMultipleCoilsRequest,
    WriteSingleCoilRequest,
)
from pymodbus.pdu.register_message import (
    ReadHoldingRegistersRequest,
    ReadHoldingRegistersResponse,
    ReadInputRegistersRequest,
    ReadInputRegistersResponse,
)
from pymodbus.simulator import SimDevice

from ..listen import bind_errno, listen_error, quiet_listen_errors
from . import compat

log = logging.getLogger("plc_runtime.comm.modbus")

Gate = Callable[[ModbusPDU], int | None]


_AnyQuantity = compat.AnyQuantity  # decode any quantity; the gate answers 03 outside the spec


class ReadCoils(_AnyQuantity, ReadCoilsRequest):
    pass


class ReadDiscreteInputs(_AnyQuantity, ReadDiscreteInputsRequest):
    pass


class _PackedEncode:
    """Encode a register response with one ``struct.pack`` (pymodbus packs register by
    register and string-concatenates: 26 us of the ~80 us a 125-register read costs)."""

    registers: Sequence[int]

    def encode(self) -> bytes:
        n = len(self.registers)
        return struct.pack(f">B{n}H", 2 * n, *self.registers)


class _HoldingResponse(_PackedEncode, ReadHoldingRegistersResponse):
    pass


class _InputResponse(_PackedEncode, ReadInputRegistersResponse):
    pass


class _ReadRegisters(_AnyQuantity):
    """FC3/FC4 answered with a packed response; otherwise pymodbus' request."""

    response: type[ModbusPDU]
    function_code: int
    address: int
    count: int
    transaction_id: int

    async def datastore_update(self, context: Any, device_id: int) -> ModbusPDU:
        values = await compat.read_datastore(
            context, device_id, self.function_code, self.address, self.count
        )
        if isinstance(values, ExcCodes):
            return ExceptionResponse(self.function_code, values)
        return self.response(registers=values, dev_id=device_id, transaction_id=self.transaction_id)


class ReadHoldingRegisters(_ReadRegisters, ReadHoldingRegistersRequest):
    response = _HoldingResponse


class ReadInputRegisters(_ReadRegisters, ReadInputRegistersRequest):
    response = _InputResponse


class WriteMultipleCoils(_AnyQuantity, WriteMultipleCoilsRequest):
    pass


class WriteSingleCoil(WriteSingleCoilRequest):
    """FC5 that remembers the raw 16-bit value (only 0xFF00 and 0x0000 are legal)."""

    raw_value: int = 0

    def decode(self, data: bytes) -> None:
        super().decode(data)
        self.raw_value = struct.unpack(">H", data[2:4])[0]


STRICT_PDUS: list[type[ModbusPDU]] = [
    ReadCoils,
    ReadDiscreteInputs,
    ReadHoldingRegisters,
    ReadInputRegisters,
    WriteMultipleCoils,
    WriteSingleCoil,
]


SERVED_FCS = frozenset({1, 2, 3, 4, 5, 6, 15, 16})
# longest PDU framed (the spec's is 253 bytes, in a 260-byte ADU): FC15/16 with byte count
# 255, so an over-long write (FC16 of 124 registers) still gets its 03 answer; a longer
# length field closes the connection
MAX_FRAMED_PDU = 6 + 255
MAX_PENDING = 16  # requests of one connection parsed and waiting for their answers
# SO_SNDBUF of each connection (Linux doubles it for its bookkeeping): a few hundred of the
# longest answers; a fixed size turns off the kernel's send-buffer auto-tuning
SEND_BUFFER = 32 * 1024


def unacked_bytes(sock: Any) -> int:
    """Bytes written to a TCP socket that its peer has not acknowledged (Linux SIOCOUTQ);
    0 where the platform cannot tell."""
    try:
        raw = fcntl.ioctl(sock.fileno(), termios.TIOCOUTQ, b"\0\0\0\0")
    except (OSError, ValueError):
        return 0
    return int(struct.unpack("i", raw)[0])


def pdu_length_ok(pdu: bytes) -> bool:
    """Whether a PDU of a served function code has the length its fields imply."""
    fc = pdu[0]
    if fc not in (15, 16):
        return len(pdu) == 5  # FC, address, quantity or value
    if len(pdu) < 6:
        return False
    count, byte_count = struct.unpack_from(">HB", pdu, 3)
    want = (count + 7) // 8 if fc == 15 else 2 * count
    return byte_count == want and len(pdu) == 6 + byte_count


class _Handler(compat.ConnectionHandler):
    """One client connection: framing, gated requests in order, activity time, back-pressure."""

    server: GuardedTcpServer

    def __init__(self, owner: GuardedTcpServer) -> None:
        super().__init__(owner)
        self.last_rx = time.monotonic()
        self.peer = "?"
        self._rx = b""  # our own buffer: pymodbus clears recv_buffer whenever it sends
        self._pending: collections.deque[ModbusPDU] = collections.deque()
        self._worker: asyncio.Task[None] | None = None
        self._close_when_done = False
        self._write_paused = False
        self._read_paused = False
        self._sock: Any = None
        self.sent_bytes = 0  # answers handed to the transport
        self.last_delivery = time.monotonic()  # last time the client took answers, or owed none
        self._delivered = 0

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        super().connection_made(transport)
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if peer else "?"
        self._sock = transport.get_extra_info("socket")
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
        self.server.on_connection(self)

    def send(self, data: bytes, addr: tuple[Any, ...] | None = None) -> None:
        if self.transport:
            self.sent_bytes += len(data)
        super().send(data, addr)

    def delivery_stalled(self, now: float, timeout_s: float) -> bool:
        """Whether answers are owed and the client took none of them for ``timeout_s``."""
        transport = self.transport
        if not isinstance(transport, asyncio.WriteTransport) or self._sock is None:
            return False
        owed = transport.get_write_buffer_size() + unacked_bytes(self._sock)
        delivered = self.sent_bytes - owed
        if owed == 0 or delivered != self._delivered:
            self._delivered = delivered
            self.last_delivery = now
            return False
        return now - self.last_delivery > timeout_s

    def on_disconnected(self) -> None:
        self._pending.clear()
        self._rx = b""
        if self._worker is not None:
            self._worker.cancel()

    def data_received(self, data: bytes) -> None:
        if self._close_when_done or not self.transport:
            return  # after a bad header the rest of the stream has no frame boundaries
        self._rx += data
        self._parse()

    # a client that does not read its answers: stop reading its requests until it does
    def pause_writing(self) -> None:
        self._write_paused = True
        self._flow()

    def resume_writing(self) -> None:
        self._write_paused = False
        self._parse()

    def _parse(self) -> None:
        """Take the complete frames off the buffer, up to ``MAX_PENDING`` waiting requests."""
        buf, pos = self._rx, 0
        while (
            len(buf) - pos >= 6
            and len(self._pending) < MAX_PENDING
            and not self._write_paused
            and not self._close_when_done
        ):
            _tid, proto, length = struct.unpack_from(">HHH", buf, pos)
            if proto != 0 or not 2 <= length <= MAX_FRAMED_PDU + 1:
                self._bad_header(proto, length)
                buf, pos = b"", 0
                break
            end = pos + 6 + length
            if len(buf) < end:
                break  # wait for the rest of the frame
            self._frame(buf[pos:end])
            pos = end
            self.last_rx = time.monotonic()
        self._rx = buf[pos:]
        if self._pending and self._worker is None and self.transport:
            self._worker = asyncio.get_running_loop().create_task(self._serve_pending())
        self._flow()

    def _flow(self) -> None:
        """Pause reading while the queue is full or the client is not reading; resume after."""
        transport = self.transport
        if not isinstance(transport, asyncio.ReadTransport) or transport.is_closing():
            return
        pause = self._write_paused or len(self._pending) >= MAX_PENDING
        if pause and not self._read_paused:
            transport.pause_reading()
        elif not pause and self._read_paused:
            transport.resume_reading()
        self._read_paused = pause

    def _bad_header(self, proto: int, length: int) -> None:
        self.server.framing_errors += 1
        log.info(
            "Modbus: closing connection from %s: MBAP header with protocol id %d, length %d "
            "(must be 0 and 2..%d)",
            self.peer,
            proto,
            length,
            MAX_FRAMED_PDU + 1,
        )
        self._close_when_done = True
        if self._worker is None and not self._pending:
            self.close()

    def _frame(self, frame: bytes) -> None:
        tid, _proto, _length, unit = struct.unpack_from(">HHHB", frame)
        pdu = frame[7:]
        fc = pdu[0]
        if fc not in SERVED_FCS:
            self.server.gate_refused(fc, ExcCodes.ILLEGAL_FUNCTION)
            self._pending.append(ExceptionResponse(fc, ExcCodes.ILLEGAL_FUNCTION, unit, tid))
            return
        request = compat.decode_request(self.server, pdu) if pdu_length_ok(pdu) else None
        if request is None:
            self.server.malformed_pdus += 1
            log.debug("Modbus: FC%d PDU of %d bytes is malformed: %s", fc, len(pdu), pdu.hex())
            self._pending.append(ExceptionResponse(fc, ExcCodes.ILLEGAL_VALUE, unit, tid))
            return
        request.dev_id = unit
        request.transaction_id = tid
        self._pending.append(request)

    async def _serve_pending(self) -> None:
        try:
            while self._pending and self.transport:
                pdu = self._pending.popleft()
                if isinstance(pdu, ExceptionResponse):
                    self.server_send(pdu, None)
                else:
                    compat.set_request(self, pdu)
                    await self.handle_request()
                if not self._pending:
                    self._parse()  # frames that waited in the buffer while the queue was full
        finally:
            self._worker = None
            if self._close_when_done and self.transport:
                self.close()

    async def handle_request(self) -> None:
        pdu = compat.current_request(self)
        if pdu is None:
            return
        code = self.server.gate(pdu)
        if code is None:
            await super().handle_request()
            return
        response = ExceptionResponse(pdu.function_code, code)
        response.transaction_id = pdu.transaction_id
        response.dev_id = pdu.dev_id
        self.server_send(response, None)


class GuardedTcpServer(compat.TcpServer):
    """``ModbusTcpServer`` with a request gate, a connection limit and an idle timeout.

    Must be created inside the event loop that serves it.
    """

    def __init__(
        self,
        device: SimDevice,
        *,
        address: tuple[str, int],
        gate: Gate,
        max_connections: int,
        idle_timeout_s: float,
    ) -> None:
        super().__init__(device, address=address, custom_pdu=list(STRICT_PDUS))
        self.gate = gate
        self.unknown_function_codes = 0
        self.framing_errors = 0  # connections closed for a bad MBAP header
        self.malformed_pdus = 0  # served function codes with a wrong PDU length (03)
        self.max_connections = max_connections
        self.idle_timeout_s = idle_timeout_s
        self.refused_connections = 0
        self.idle_closed = 0
        self.stalled_closed = 0  # connections aborted because their client read no answers
        self._reaper: asyncio.Task[None] | None = None
        self._listener: Any = None

    def gate_refused(self, function_code: int, code: int) -> None:
        """A request refused before it reached the gate (an unknown function code)."""
        self.unknown_function_codes += 1
        log.debug("Modbus: unknown function code %d refused (%02X)", function_code, code)

    def new_connection(self) -> _Handler:
        return _Handler(self)

    def on_connection(self, handler: _Handler) -> None:
        if len(compat.connection_handlers(self)) > self.max_connections:
            self.refused_connections += 1
            log.warning(
                "Modbus: refused connection from %s: max_connections = %d reached",
                handler.peer,
                self.max_connections,
            )
            handler.close()
        else:
            log.debug("Modbus: connection from %s", handler.peer)

    @property
    def connections(self) -> int:
        return len(compat.connection_handlers(self))

    @property
    def bound_address(self) -> tuple[str, int]:
        """The (host, port) it listens on (the real port when asked for port 0)."""
        sockets = getattr(self._listener, "sockets", None) or ()
        if not sockets:
            raise RuntimeError("the Modbus server is not listening")
        host, port = sockets[0].getsockname()[:2]
        return str(host), int(port)

    async def start(self) -> None:
        """Listen; returns once listening. OSError if the address cannot be used."""
        host, port = compat.listen_address(self) or ("", 0)
        try:
            # pymodbus warns "Failed to start server" before we raise the sentence that says why
            with quiet_listen_errors(compat.LOGGER):
                await self.serve_forever(background=True)
        except RuntimeError as exc:  # pymodbus keeps the OSError to itself: bind to learn why
            code = bind_errno(host, port)
            raise listen_error("Modbus TCP", host, port, "--modbus-port", code) from exc
        self._listener = compat.listener(self)
        self._reaper = asyncio.create_task(self._reap_idle(), name="modbus idle timeout")

    async def stop(self) -> None:
        """Close every connection and the listener."""
        if self._reaper is not None:
            self._reaper.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._reaper
            self._reaper = None
        listener, self._listener = self._listener, None
        await self.shutdown()
        if listener is not None:
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(listener.wait_closed(), 5.0)

    async def _reap_idle(self) -> None:
        period = min(1.0, max(0.02, self.idle_timeout_s / 4))
        while True:
            await asyncio.sleep(period)
            now = time.monotonic()
            for handler in compat.connection_handlers(self):
                if not isinstance(handler, _Handler):
                    continue
                if now - handler.last_rx > self.idle_timeout_s:
                    self.idle_closed += 1
                    why = "idle"
                elif handler.delivery_stalled(now, self.idle_timeout_s):
                    self.stalled_closed += 1
                    why = "reading none of its answers"
                else:
                    continue
                log.info(
                    "Modbus: closed connection from %s: %s for more than %g s",
                    handler.peer,
                    why,
                    self.idle_timeout_s,
                )
                self._abort(handler)

    @staticmethod
    def _abort(handler: _Handler) -> None:
        transport = handler.transport
        handler.close()
        if isinstance(transport, asyncio.WriteTransport):
            # close() would keep the socket until a client that does not read took its
            # unsent answers
            transport.abort()

"""The tag table: a numpy-backed process image, typed handles, snapshots and the write door.

Storage is one flat byte buffer per run (``ProcessImage.buffer``), which the caller may
supply (e.g. a ``multiprocessing.shared_memory`` block). Tags of the same storage dtype are
packed together, largest items first, so each dtype group is one aligned typed numpy view
into that buffer. A ``Handle`` is (view, index): programs read and write through it with no
dict lookup per scan.

Everything outside the scan goes through two doors:

* ``Snapshot``: an immutable copy of the buffer taken when a scan completed. Every value of
  a snapshot comes from the same scan, so a client can never see a torn value.
* ``validate_writes`` + ``WriteQueue``: a client's request is checked as a whole against
  type, range and access; a rejected request changes nothing and says why per tag; an
  accepted one is queued and the engine applies all queued requests together at the next
  input latch.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import numpy as np

from .iectypes import IecType, ValueError_
from .tagspec import TagSpec

T = TypeVar("T", bool, int, float)


class UnknownTag(KeyError):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.name = name

    def __str__(self) -> str:
        return f"no tag named '{self.name}'"


@dataclass(frozen=True, slots=True)
class Slot:
    """Where a tag lives: its dtype group, index in the group, and byte offset in the buffer."""

    spec: TagSpec
    dtype: np.dtype
    index: int
    offset: int


class Layout:
    """The frozen mapping of tag names to places in the buffer."""

    def __init__(self, specs: Iterable[TagSpec]) -> None:
        self.specs: dict[str, TagSpec] = {}
        for s in specs:
            if s.name in self.specs:
                raise ValueError(f"tag '{s.name}' declared twice")
            self.specs[s.name] = s
        by_dtype: dict[np.dtype, list[TagSpec]] = {}
        for s in self.specs.values():
            by_dtype.setdefault(s.type.info.dtype, []).append(s)
        # largest items first keeps every group aligned to its item size
        self.groups: list[tuple[np.dtype, int, int]] = []  # (dtype, byte offset, count)
        self.slots: dict[str, Slot] = {}
        offset = 0
        for dt in sorted(by_dtype, key=lambda d: (-d.itemsize, d.str)):
            members = by_dtype[dt]
            self.groups.append((dt, offset, len(members)))
            for i, s in enumerate(members):
                self.slots[s.name] = Slot(s, dt, i, offset + i * dt.itemsize)
            offset += len(members) * dt.itemsize
        self.nbytes = max(offset, 1)

    def __contains__(self, name: object) -> bool:
        return name in self.specs

    def __len__(self) -> int:
        return len(self.specs)

    def slot(self, name: str) -> Slot:
        try:
            return self.slots[name]
        except KeyError:
            raise UnknownTag(name) from None

    def views(self, buf: np.ndarray) -> dict[np.dtype, np.ndarray]:
        """Typed views of each dtype group into ``buf`` (a uint8 array of nbytes)."""
        return {dt: buf[off : off + n * dt.itemsize].view(dt) for dt, off, n in self.groups if n}


def _to_py(typ: IecType, raw: object) -> bool | int | float:
    if typ is IecType.BOOL:
        return bool(raw)
    if typ.is_float:
        return float(raw)  # type: ignore[arg-type]
    return int(raw)  # type: ignore[call-overload]


class Handle(Generic[T]):
    """Typed access to one tag of a ProcessImage: ``h.value`` reads, ``h.value = x`` writes.

    A handle holds a typed ``memoryview`` of the tag's dtype group (item access on a
    memoryview costs about half of numpy's). Writes from programs are stored with the tag's
    type: an integer that does not fit raises OverflowError, which faults the task; ranges
    are for client writes.
    """

    __slots__ = ("_i", "_mv", "name", "spec", "writable")

    def __init__(self, spec: TagSpec, mv: Any, index: int, writable: bool) -> None:
        self.spec = spec
        self.name = spec.name
        self._mv: Any = mv  # a memoryview cast to the dtype (typeshed types items as int)
        self._i = index
        self.writable = writable

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}={self.value!r}>"

    @property
    def value(self) -> T:
        raise NotImplementedError

    @value.setter
    def value(self, v: T) -> None:
        raise NotImplementedError

    @property
    def cell(self) -> tuple[Any, int]:
        """``(memoryview, index)`` of the tag, for an I/O driver's per-scan loop: reading
        ``mv[index]`` gives the stored item (0/1 for a BOOL); storing there skips the
        handle's write check and coercion, so a store that raises must be redone through
        ``value``."""
        return self._mv, self._i

    def _refuse(self) -> None:
        raise PermissionError(f"tag '{self.name}' was bound read-only; bind it with write=True")


class BoolHandle(Handle[bool]):
    __slots__ = ()

    @property
    def value(self) -> bool:
        return self._mv[self._i] != 0

    @value.setter
    def value(self, v: bool) -> None:
        if not self.writable:
            self._refuse()
        self._mv[self._i] = 1 if v else 0


class IntHandle(Handle[int]):
    __slots__ = ()

    @property
    def value(self) -> int:
        v: int = self._mv[self._i]
        return v

    @value.setter
    def value(self, v: int) -> None:
        if not self.writable:
            self._refuse()
        try:
            self._mv[self._i] = v
        except TypeError:  # a float with no fraction, a numpy integer: as int
            self._store(int(v))
        except ValueError:
            self._store(v)

    def _store(self, v: int) -> None:
        try:
            self._mv[self._i] = v
        except ValueError:
            raise OverflowError(f"{v} does not fit tag '{self.name}' ({self.spec.type})") from None


class FloatHandle(Handle[float]):
    __slots__ = ()

    @property
    def value(self) -> float:
        v: float = self._mv[self._i]
        return v

    @value.setter
    def value(self, v: float) -> None:
        if not self.writable:
            self._refuse()
        try:
            self._mv[self._i] = v
        except OverflowError:  # too large for a REAL: store inf, which faults the task
            self._mv[self._i] = math.copysign(math.inf, v)
        except TypeError:
            self._mv[self._i] = float(v)


class ProcessImage:
    """The live image the scan reads and writes. Only the engine thread touches it."""

    def __init__(self, layout: Layout, buffer: memoryview | bytearray | None = None) -> None:
        self.layout = layout
        if buffer is None:
            self.buffer = np.zeros(layout.nbytes, dtype=np.uint8)
        else:
            self.buffer = np.frombuffer(buffer, dtype=np.uint8, count=layout.nbytes)
        self._views = layout.views(self.buffer)
        # ndarray.data: a memoryview in the array's own item format ('f', 'h', 'I', ...)
        self._mviews: dict[np.dtype, Any] = {dt: v.data for dt, v in self._views.items()}
        self.reset_to_initial()

    def reset_to_initial(self) -> None:
        for name, spec in self.layout.specs.items():
            self.set(name, spec.initial)

    @classmethod
    def from_snapshot(cls, snap: Snapshot) -> ProcessImage:
        """A live image holding the values of ``snap`` (a given buffer is reset to the
        initial values; this keeps what the scan left)."""
        img = cls(snap.layout)
        img.buffer[:] = np.frombuffer(snap.data, dtype=np.uint8, count=snap.layout.nbytes)
        return img

    def view(self, slot: Slot) -> np.ndarray:
        return self._views[slot.dtype]

    def get(self, name: str) -> bool | int | float:
        s = self.layout.slot(name)
        return _to_py(s.spec.type, self._views[s.dtype][s.index])

    def set(self, name: str, value: bool | int | float) -> None:
        """Store ``value`` unchecked (engine use); client values go through validate_writes."""
        s = self.layout.slot(name)
        self._views[s.dtype][s.index] = value

    def handle(
        self, name: str, *, write: bool = False
    ) -> Handle[bool] | Handle[int] | Handle[float]:
        s = self.layout.slot(name)
        typ = s.spec.type
        mv = self._mviews[s.dtype]
        if typ is IecType.BOOL:
            return BoolHandle(s.spec, mv, s.index, write)
        if typ.is_float:
            return FloatHandle(s.spec, mv, s.index, write)
        return IntHandle(s.spec, mv, s.index, write)

    def values(self) -> dict[str, bool | int | float]:
        return {name: self.get(name) for name in self.layout.specs}

    def freeze(self, **meta: object) -> Snapshot:
        return Snapshot(self.layout, self.buffer.tobytes(), **meta)  # type: ignore[arg-type]


class Snapshot(Mapping[str, bool | int | float]):
    """An immutable image of the tag table as one scan left it.

    ``cycle`` is the PLC-wide cycle count when it was taken, ``t_s`` the engine time (s since
    start), ``wall_time`` the UNIX time of publication (for OPC UA source timestamps),
    ``task`` the task whose cycle produced it, ``faults`` the tag names whose sensor is in
    fault (StatusCode Bad for clients).
    """

    __slots__ = ("_views", "cycle", "data", "faults", "layout", "t_s", "task", "wall_time")

    def __init__(
        self,
        layout: Layout,
        data: bytes,
        *,
        cycle: int = 0,
        t_s: float = 0.0,
        wall_time: float = 0.0,
        task: str = "",
        faults: frozenset[str] = frozenset(),
    ) -> None:
        self.layout = layout
        self.data = data
        self.cycle = cycle
        self.t_s = t_s
        self.wall_time = wall_time
        self.task = task
        self.faults = faults
        self._views: dict[np.dtype, np.ndarray] | None = None

    def array(self, dtype: np.dtype) -> np.ndarray:
        """The read-only typed view of one dtype group (fast bulk access for adapters)."""
        if self._views is None:
            self._views = self.layout.views(np.frombuffer(self.data, dtype=np.uint8))
        return self._views[dtype]

    def __getitem__(self, name: str) -> bool | int | float:
        s = self.layout.slot(name)
        return _to_py(s.spec.type, self.array(s.dtype)[s.index])

    def raw(self, name: str) -> bytes:
        """The stored bytes of one tag (native byte order)."""
        s = self.layout.slot(name)
        return self.data[s.offset : s.offset + s.dtype.itemsize]

    def __iter__(self) -> Iterator[str]:
        return iter(self.layout.specs)

    def __len__(self) -> int:
        return len(self.layout.specs)

    def __repr__(self) -> str:
        return f"<Snapshot cycle={self.cycle} t={self.t_s:.3f}s task={self.task!r}>"


# --- the write door ---------------------------------------------------------------------


class WriteRejected(ValueError):
    """A whole write request refused. ``errors`` maps tag name to (reason, message).

    Reasons: 'unknown' (no such tag), 'access' (not writable by clients), 'type', 'range',
    'nan' (not a finite number), 'empty' (nothing to write), 'busy' (too many writes
    pending), 'timeout' (the engine did not latch it within the write timeout; it never
    will), 'offline' (the engine is not running).
    """

    def __init__(self, errors: Mapping[str, tuple[str, str]]) -> None:
        self.errors = dict(errors)
        super().__init__(
            "write refused, nothing changed: "
            + "; ".join(f"{n}: {m}" for n, (_r, m) in self.errors.items())
        )


_ticket_ids = itertools.count(1)

# the life of a WriteTicket: PENDING -> LATCHED (the engine took it into its image) ->
# APPLIED (a published snapshot shows it: the write is acknowledged); or PENDING ->
# CANCELLED (its door gave up; the engine will never apply it); or LATCHED -> LOST (taken by
# an engine that died before publishing it)
PENDING, LATCHED, APPLIED, CANCELLED, LOST = "pending", "latched", "applied", "cancelled", "lost"
_FINAL = frozenset({APPLIED, CANCELLED, LOST})


@dataclass(eq=False)
class WriteTicket:
    """An accepted request on its way to the engine, and how it ended.

    The engine ``claim``s it at the input latch (False if it was cancelled: then it is
    dropped), applies it, and calls ``mark_applied`` once the snapshot that shows it is
    published. A door that waited too long calls ``cancel``: True means the engine will
    never apply it, False that the engine already took it (wait for the outcome), None
    (remote tickets only) that it cannot tell this moment (ask again). Claim and cancel
    exclude each other, so a ticket is either applied or cancelled, never both.
    """

    items: tuple[tuple[Slot, bool | int | float], ...]
    source: str
    id: int = field(default_factory=lambda: next(_ticket_ids))
    applied_cycle: int | None = None
    state: str = PENDING
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _done: threading.Event = field(default_factory=threading.Event, repr=False)
    _callbacks: list[Callable[[WriteTicket], None]] = field(default_factory=list, repr=False)

    @property
    def names(self) -> list[str]:
        return [slot.spec.name for slot, _v in self.items]

    def claim(self) -> bool:
        """The engine takes it (PENDING -> LATCHED); False if it was cancelled meanwhile."""
        with self._lock:
            if self.state != PENDING:
                return False
            self.state = LATCHED
            return True

    def mark_applied(self, cycle: int) -> None:
        """The snapshot of ``cycle``, now published, shows it."""
        self._finish(APPLIED, cycle)

    def mark_lost(self) -> None:
        """Taken by an engine that is gone without publishing it."""
        self._finish(LOST)

    def cancel(self) -> bool | None:
        """Give up on it: True if it will never be applied (it is CANCELLED now, or was
        already lost), False if the engine took it; see the class docstring."""
        with self._lock:
            if self.state == PENDING:
                self.state = CANCELLED
            elif self.state in (LATCHED, APPLIED):
                return False
        self._fire()
        return True

    def _finish(self, state: str, cycle: int | None = None) -> None:
        with self._lock:
            if self.state in _FINAL:
                return
            self.state = state
            if cycle is not None:
                self.applied_cycle = cycle
        self._fire()

    def _fire(self) -> None:
        with self._lock:
            callbacks, self._callbacks = self._callbacks, []
        self._done.set()
        for cb in callbacks:
            cb(self)

    def done(self) -> bool:
        return self.state in _FINAL

    def add_done_callback(self, fn: Callable[[WriteTicket], None]) -> None:
        """Call ``fn(ticket)`` once it is applied, cancelled or lost (from whichever thread
        finishes it; at once if it is finished already)."""
        with self._lock:
            if self.state not in _FINAL:
                self._callbacks.append(fn)
                return
        fn(self)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until it is finished (thread clients only; the engine never waits)."""
        return self._done.wait(timeout)


def validate_writes(
    layout: Layout,
    writes: Mapping[str, object] | Iterable[tuple[str, object]],
    *,
    source: str = "client",
    allow_read_only: bool = False,
) -> WriteTicket:
    """Check a whole request; return a ticket of stored values, or raise WriteRejected."""
    pairs = list(writes.items()) if isinstance(writes, Mapping) else list(writes)
    if not pairs:
        raise WriteRejected({"": ("empty", "the request holds no values")})
    errors: dict[str, tuple[str, str]] = {}
    items: list[tuple[Slot, bool | int | float]] = []
    for name, value in pairs:
        slot = layout.slots.get(name)
        if slot is None:
            errors[name] = ("unknown", f"no tag named '{name}'")
            continue
        if not (slot.spec.writable or allow_read_only):
            errors[name] = ("access", f"'{name}' is read-only for clients")
            continue
        try:
            items.append((slot, slot.spec.check(value)))
        except ValueError_ as exc:
            errors[name] = (exc.reason, str(exc))
    if errors:
        raise WriteRejected(errors)
    return WriteTicket(tuple(items), source)


class WriteQueue:
    """Thread-safe FIFO of accepted requests between the comm side and the engine."""

    def __init__(self, maxlen: int = 10_000) -> None:
        self._lock = threading.Lock()
        self._items: list[WriteTicket] = []
        self.maxlen = maxlen

    def put(self, ticket: WriteTicket) -> None:
        with self._lock:
            if len(self._items) >= self.maxlen:
                raise WriteRejected(
                    {t.spec.name: ("busy", "too many pending writes") for t, _v in ticket.items}
                )
            self._items.append(ticket)

    def drain(self) -> list[WriteTicket]:
        if not self._items:  # cheap unlocked peek; a racing put is seen next latch
            return []
        with self._lock:
            items, self._items = self._items, []
        return items

    def __len__(self) -> int:
        return len(self._items)

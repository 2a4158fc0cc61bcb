"""The safe state: the value each output holds when no running task drives it.

A tag's ``safe`` value is declared once, on the tag, in the project file: it is the
substitute value of an output channel, as an S7 output module is given one ("reaction to
CPU STOP: output substitute value") and takes it whatever block wrote the channel. So the
safe state is a property of the project, the same whoever puts the PLC there:

* only an **output** (a tag some program binds with ``write=True``) may declare ``safe``;
  ``unowned_safe_tags`` finds the others, which the engine refuses at load, so that
  "every tag with a safe value" and "every output with a safe value" are the same set;
* a **task** in STOP or FAULT puts the outputs it writes to their safe values (the other
  tasks keep driving theirs: a faulted task stops only its own part of the plant);
* when **no task runs** (the PLC in STOP, every task faulted, the engine process dead and
  the supervisor showing FAULT), that is every tag that declares a safe value.

Both the engine and the supervisor call ``SafeState.apply``; nothing else writes safe values.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from .tags import Layout, ProcessImage, Slot
from .tagspec import TagSpec

Value = bool | int | float


class SafeState:
    """The safe values of the named outputs (of every tag that declares one when ``outputs``
    is None), as (slot, value) pairs resolved once."""

    def __init__(self, layout: Layout, outputs: Iterable[str] | None = None) -> None:
        names = layout.specs if outputs is None else outputs
        pairs: list[tuple[Slot, Value]] = []
        for name in names:
            spec = layout.specs[name]
            if spec.safe is not None:
                pairs.append((layout.slot(name), spec.safe))
        self.pairs: tuple[tuple[Slot, Value], ...] = tuple(pairs)

    @property
    def names(self) -> list[str]:
        return [slot.spec.name for slot, _v in self.pairs]

    def apply(self, image: ProcessImage) -> None:
        """Put every output of this safe state to its safe value in ``image``."""
        for slot, value in self.pairs:
            image.view(slot)[slot.index] = value


def unowned_safe_tags(specs: Mapping[str, TagSpec], written: Iterable[str]) -> list[str]:
    """The tags that declare a ``safe`` value but that no program writes (not outputs)."""
    owned = set(written)
    return [n for n, s in specs.items() if s.safe is not None and n not in owned]

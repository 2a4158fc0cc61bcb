"""Mode commands written as tags are taken by the pressure PID exactly once (issue 19, 1).

A command is the write {Mode: m, ModeActivate: TRUE}, from any door. The pressure loop
calls the block every 4th scan, the status publish runs every 10th and writes the block's
Mode back to the Mode pin: a write-back between a client's write and the block's next call
used to put the old Mode back, and the command was lost (about 15 % of the phases); a
command written right after the block took one got no rising edge at the block's next call
and was lost too. The
cadences repeat every lcm(4, 8, 10) = 40 scans, so writing at each of the 40 phases covers
every timing there is; the record of State changes must be the modes written, in order.
Two commands written before the block's next call are one, the last (as on an S7): a door
that must not merge them waits for ModeActivate to fall, as the OPC UA methods do.
"""

from __future__ import annotations

import random
from collections.abc import Callable

import pytest

from plc_runtime.default_project.programs.spray_cascade import SprayCascade
from plc_runtime.testing import PlcHarness

Cascade = Callable[..., PlcHarness]
PERIOD = 40  # scans: lcm of pressure_every 4, flow_every 8, status_every 10


def program(plc: PlcHarness) -> SprayCascade:
    prog = plc.engine.tasks[0].programs[0]
    assert isinstance(prog, SprayCascade)
    return prog


class Driver:
    """Writes mode commands at chosen scan phases and records every change of State."""

    def __init__(self, plc: PlcHarness) -> None:
        self.plc = plc
        self.prog = program(plc)
        self.last = self.prog.pid.state.State
        self.changes: list[int] = []

    def scan(self, n: int = 1) -> None:
        for _ in range(n):
            self.plc.scan(1)
            s = self.prog.pid.state.State
            if s != self.last:
                self.changes.append(s)
                self.last = s

    def to_phase(self, phase: int) -> None:
        """Scan until the next scan (the one that latches a write) has this phase."""
        self.scan((phase - 1 - self.prog.n_scan) % PERIOD)

    def command(self, mode: int) -> None:
        self.plc.write_many({"pid.pressure.Mode": mode, "pid.pressure.ModeActivate": True})


@pytest.mark.parametrize(
    ("cycle", "gap"),
    [
        ((4, 3), None),
        ((4, 3), 0),
        ((4, 3), 1),
        ((4, 3), 3),
        ((2, 3), None),  # StartFineTuning from automatic, then back (the issue: "ignored")
        ((4, 2, 3), None),  # manual, StartFineTuning, SetMode(3) (the issue: both ignored)
    ],
)
def test_a_command_at_every_phase_of_the_cadences_is_taken_once(
    cascade: Cascade, cycle: tuple[int, ...], gap: int | None
) -> None:
    """The modes of ``cycle`` in turn, one at each phase; ``gap``: a second command is
    written that many scans after the block took the first (its ModeActivate back to
    FALSE), before the block's next call; None: no second one."""
    plc = cascade()
    plc.run_for(3.0)
    d = Driver(plc)
    expected: list[int] = []
    modes = iter(cycle * PERIOD * 2)
    for phase in range(PERIOD):
        d.to_phase(phase)
        mode = next(modes)
        d.command(mode)
        expected.append(mode)
        if gap is not None:
            d.scan(1)
            while plc.read("pid.pressure.ModeActivate"):
                d.scan(1)
            d.scan(gap)
            mode = next(modes)
            d.command(mode)
            expected.append(mode)
        d.scan(2 * PERIOD // 4 + 3)  # two block calls and a little more
        assert plc.read("pid.pressure.ModeActivate") is False
        assert plc.read("pid.pressure.State") == expected[-1]
    assert d.changes == expected


def test_a_thousand_alternating_commands_at_random_moments(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(3.0)
    d = Driver(plc)
    rng = random.Random(19)
    modes = [4, 3] * 500
    for mode in modes:
        d.command(mode)
        d.scan(1)
        while plc.read("pid.pressure.ModeActivate"):  # a door that waits for the answer
            d.scan(1)
        d.scan(rng.randrange(0, PERIOD))
    assert d.changes == modes
    assert plc.read("pid.pressure.State") == 3 and plc.read("spray.spraying")


def test_a_mode_written_alone_waits_for_the_block_and_is_not_put_back(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(3.0)
    d = Driver(plc)
    d.to_phase(PERIOD - 1)  # latched on scan 39: the status publish (40) comes before the
    plc.write("pid.pressure.Mode", 4)  # block's next call (41)
    d.scan(3)
    assert plc.read("pid.pressure.Mode") == 4  # not put back to 3
    assert program(plc).pid.state.Mode == 4  # the block took it as its Mode (in/out pin)
    assert plc.read("pid.pressure.State") == 3  # without ModeActivate: no switch
    plc.write("pid.pressure.ModeActivate", True)
    d.scan(6)
    assert d.changes == [4]

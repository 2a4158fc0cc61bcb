"""The fuzzy PID's knowledge base as data: the seven sets, their triangles, the rule tables.

Rule tables follow the orientation of the paper's Table 1: **rows are EC** (NB at the top
down to PB), **columns are E** (NB on the left to PB on the right). Each gain's table is
seven strings of seven space-separated set names, one string per EC row, so a project
file can write it the way the paper prints it::

    rules:
      kp: ["PB PB PM PM PS PS ZO",   # EC = NB
           ...]

Set names are NB NM NS ZO PS PM PB; ``0``, ``Z`` and ``ZE`` are accepted for ZO.

``PAPER_RULES`` is Table 1 of Mustak et al. as printed, with its one erratum fixed: the cell
EC = NS, E = NM reads "PM,NM,B", which names no set; the classic table has NB there for
ΔKd, so we read it as PM,NM,NB.
``CLASSIC_RULES`` is the standard fuzzy self-tuning PID table the paper's one derives from
(usually printed with rows E; here transposed to rows EC). The two agree in every cell but
two, both in the EC = PM row, which the paper prints as

* E = NM: "PS,NS,NM" (classic ZO,ZO,NS; the paper's cell repeats the one above it), and
* E = NS: "PS,PS,NS" (classic NS,PS,NS),

so the paper's ΔKp and ΔKi rows EC = PM are not monotone in E while all its other rows
are. We keep them as printed (they are valid set names, not typos we can prove); a project
picks ``rules: classic`` to use the standard table instead.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
import numpy.typing as npt

SET_NAMES: tuple[str, ...] = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
_ALIASES = {"0": "ZO", "Z": "ZO", "ZE": "ZO", "Z0": "ZO"}
UNIVERSE = 6.0
"""Half-width of the quantised universes of E, EC and the outputs: [-6, 6]."""


class FuzzyConfigError(ValueError):
    """A rule table or a set of memberships that cannot be used; the message says why."""


def set_index(name: str) -> int:
    """Index 0..6 (NB..PB) of a set name; raises FuzzyConfigError for an unknown name."""
    key = _ALIASES.get(name.upper(), name.upper())
    try:
        return SET_NAMES.index(key)
    except ValueError:
        raise FuzzyConfigError(
            f"'{name}' is not a fuzzy set; use one of {' '.join(SET_NAMES)} (or 0 for ZO)"
        ) from None


def _parse_table(gain: str, rows: tuple[str, ...]) -> npt.NDArray[np.int64]:
    if len(rows) != 7:
        raise FuzzyConfigError(
            f"rule table {gain} has {len(rows)} rows; give 7 (one per EC set, NB..PB)"
        )
    out = np.empty((7, 7), dtype=np.int64)
    for i, row in enumerate(rows):
        names = row.replace(",", " ").split()
        if len(names) != 7:
            raise FuzzyConfigError(
                f"rule table {gain}, row EC={SET_NAMES[i]} has {len(names)} entries "
                f"('{row}'); give 7 set names, one per E set NB..PB"
            )
        try:
            out[i] = [set_index(n) for n in names]
        except FuzzyConfigError as exc:
            raise FuzzyConfigError(f"rule table {gain}, row EC={SET_NAMES[i]}: {exc}") from None
    return out


@dataclass(frozen=True)
class RuleTable:
    """The 3 x 49 rules: ``kp``, ``ki``, ``kd`` give the consequent set of each (EC, E) pair.

    Each is 7 strings (rows EC = NB..PB) of 7 set names (columns E = NB..PB).
    """

    kp: tuple[str, ...]
    ki: tuple[str, ...]
    kd: tuple[str, ...]

    def __post_init__(self) -> None:
        self.indices  # noqa: B018 -- validate now, so a bad table fails at load time

    @cached_property
    def indices(self) -> npt.NDArray[np.int64]:
        """Consequent set indices, shape (3, 7, 7): [gain (kp, ki, kd), EC, E]."""
        arr = np.stack([_parse_table(g, getattr(self, g)) for g in ("kp", "ki", "kd")])
        arr.setflags(write=False)
        return arr

    @classmethod
    def from_cells(cls, cells: tuple[tuple[str, ...], ...]) -> RuleTable:
        """Build from 7 rows (EC) of 7 cells (E) written like the paper: ``"PB,NB,PS"``."""
        per_gain: list[list[str]] = [[], [], []]
        for row in cells:
            parts = [c.replace(" ", "").split(",") for c in row]
            for g in range(3):
                per_gain[g].append(" ".join(p[g] for p in parts))
        return cls(tuple(per_gain[0]), tuple(per_gain[1]), tuple(per_gain[2]))


PAPER_RULES = RuleTable(
    kp=(
        "PB PB PM PM PS PS ZO",  # EC = NB
        "PB PB PM PM PS ZO ZO",  # EC = NM
        "PM PM PM PS ZO NS NM",  # EC = NS
        "PM PS PS ZO NS NM NM",  # EC = ZO
        "PS PS ZO NS NS NM NM",  # EC = PS
        "ZO PS PS NM NM NM NB",  # EC = PM
        "ZO NS NS NM NM NB NB",  # EC = PB
    ),
    ki=(
        "NB NB NB NM NM ZO ZO",
        "NB NB NM NM NS ZO ZO",
        "NM NM NS NS ZO PS PS",
        "NM NS NS ZO PS PS PM",
        "NS NS ZO PS PS PM PM",
        "ZO NS PS PM PM PB PB",
        "ZO ZO PS PM PB PB PB",
    ),
    kd=(
        "PS PS ZO ZO ZO PB PB",
        "NS NS NS NS ZO NS PM",
        "NB NB NM NS ZO PS PM",  # E = NM: the paper prints "B"; read NB (see above)
        "NB NM NM NS ZO PS PM",
        "NB NM NS NS ZO PS PS",
        "NM NM NS NS ZO PS PS",
        "PS ZO ZO ZO ZO PB PB",
    ),
)

CLASSIC_RULES = RuleTable(
    kp=(
        "PB PB PM PM PS PS ZO",
        "PB PB PM PM PS ZO ZO",
        "PM PM PM PS ZO NS NM",
        "PM PS PS ZO NS NM NM",
        "PS PS ZO NS NS NM NM",
        "ZO ZO NS NM NM NM NB",
        "ZO NS NS NM NM NB NB",
    ),
    ki=(
        "NB NB NB NM NM ZO ZO",
        "NB NB NM NM NS ZO ZO",
        "NM NM NS NS ZO PS PS",
        "NM NS NS ZO PS PS PM",
        "NS NS ZO PS PS PM PM",
        "ZO ZO PS PM PM PB PB",
        "ZO ZO PS PM PB PB PB",
    ),
    kd=(
        "PS PS ZO ZO ZO PB PB",
        "NS NS NS NS ZO NS PM",
        "NB NB NM NS ZO PS PM",
        "NB NM NM NS ZO PS PM",
        "NB NM NS NS ZO PS PS",
        "NM NS NS NS ZO PS PS",
        "PS ZO ZO ZO ZO PB PB",
    ),
)

PRESETS: dict[str, RuleTable] = {"paper": PAPER_RULES, "classic": CLASSIC_RULES}


@dataclass(frozen=True)
class RuleSpec:
    """The rule base as a project file gives it: a preset, and optionally the rows of one
    or more gains' tables (7 strings each, as in RuleTable) replacing the preset's."""

    preset: Literal["paper", "classic"] = "paper"
    kp: tuple[str, ...] = ()
    ki: tuple[str, ...] = ()
    kd: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.table()  # a bad row fails at load time

    def table(self) -> RuleTable:
        base = PRESETS[self.preset]
        if not (self.kp or self.ki or self.kd):
            return base
        return RuleTable(self.kp or base.kp, self.ki or base.ki, self.kd or base.kd)

    @classmethod
    def of(cls, table: RuleTable) -> RuleSpec:
        return cls(kp=table.kp, ki=table.ki, kd=table.kd)


@dataclass(frozen=True)
class TriangleSets:
    """Seven triangular sets NB..PB on the quantised universe [-6, 6].

    ``peaks`` are the points of full membership, strictly increasing, inside [-6, 6].
    ``half_widths`` (one per set, > 0) put each set's feet at peak ± half-width; ``None``
    puts them at the neighbouring peaks (a partition of unity; with the default peaks
    that is the paper's half-width 2, slope ±0.5). The outer sets saturate: NB is 1 left of
    its peak, PB right of its peak.
    """

    peaks: tuple[float, ...] = (-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0)
    half_widths: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        p = self.peaks
        if len(p) != 7:
            raise FuzzyConfigError(f"give 7 membership peaks (NB..PB), not {len(p)}")
        if any(not -UNIVERSE <= x <= UNIVERSE for x in p):
            raise FuzzyConfigError(f"membership peaks {p} must lie in [-6, 6]")
        if any(b <= a for a, b in itertools.pairwise(p)):
            raise FuzzyConfigError(f"membership peaks {p} must be strictly increasing")
        hw = self.half_widths
        if hw is not None and (len(hw) != 7 or any(not w > 0 for w in hw)):
            raise FuzzyConfigError(f"give 7 positive half-widths (NB..PB), not {hw}")

    def feet(self) -> tuple[tuple[float, float], ...]:
        """(left foot, right foot) of each set; the saturating sides are ±inf."""
        p = self.peaks
        out = []
        for i in range(7):
            if self.half_widths is None:
                left, right = p[max(i - 1, 0)], p[min(i + 1, 6)]
            else:
                left, right = p[i] - self.half_widths[i], p[i] + self.half_widths[i]
            out.append((-np.inf if i == 0 else left, np.inf if i == 6 else right))
        return tuple(out)

    def grades(self, x: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Membership grades of ``x`` in each set: shape (7, *x.shape)."""
        xa = np.asarray(x, dtype=np.float64)
        out = np.empty((7, *xa.shape))
        with np.errstate(invalid="ignore"):
            for i, (left, right) in enumerate(self.feet()):
                peak = self.peaks[i]
                rise = np.ones_like(xa) if i == 0 else (xa - left) / (peak - left)
                fall = np.ones_like(xa) if i == 6 else (right - xa) / (right - peak)
                out[i] = np.clip(np.minimum(rise, fall), 0.0, 1.0)
        return out


@dataclass(frozen=True)
class Memberships:
    """The sets of the two inputs and of the three outputs (ΔKp, ΔKi, ΔKd share ``out``).

    The output sets are given by their peaks only (each set's feet at its neighbours'
    peaks): the query table is built with an exact closed form that relies on at most two
    output sets overlapping anywhere.
    """

    e: TriangleSets = field(default_factory=TriangleSets)
    ec: TriangleSets = field(default_factory=TriangleSets)
    out: TriangleSets = field(default_factory=TriangleSets)

    def __post_init__(self) -> None:
        if self.out.half_widths is not None:
            raise FuzzyConfigError(
                "output sets take peaks only (their feet are the neighbouring peaks); "
                "remove out.half_widths"
            )

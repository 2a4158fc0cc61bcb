"""The fuzzy PID's run-time path: a precomputed query table, read by bilinear interpolation.

The Mamdani surface is continuous but not smooth: it bends along the lines where the
``min`` of two memberships switches (diagonals of the 2 x 2 cells of the peaks) and rises
steeply in thin wedges next to the peak crossings, where a weak rule pulls the centroid
far. A uniform grid needs a 0.015 step (~800² nodes) to keep bilinear interpolation inside
0.5 % of the output span there, so the table has two levels:

* a coarse grid with a 0.1 step over [-6, 6]² (121 x 121 nodes per gain);
* the coarse cells where bilinear interpolation misses the surface by more than
  ``refine_tol`` of the span (checked at the 3 x 3 half-step points of every cell) get
  their own (m+1) x (m+1) sub-grid, step 0.1 / m (m = 10: 0.01).

With the paper's rules about 4 % of the cells are refined; the tests check the result
against the reference inference over dense grids. Along the edge of a refined cell the
two levels can differ by at most ``refine_tol`` of the span (the coarse neighbour
interpolates the edge linearly).

``lookup`` reads one point in plain Python (a few microseconds); ``lookup_array`` reads
numpy arrays; both compute the same expressions, so they give the same floats.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from .fuzzy_infer import FloatArray, KnowledgeBase, surface
from .fuzzy_rules import UNIVERSE

COARSE_POINTS = 121
REFINE = 10
REFINE_TOL = 0.002


@dataclass(frozen=True, eq=False)
class QueryTable:
    """Two-level table of (ΔKp, ΔKi, ΔKd) over the quantised inputs (e_q, ec_q).

    ``coarse[g, i, j]`` is gain g at e_q = -6 + i h, ec_q = -6 + j h (h = 12 / (n - 1)).
    ``cell_map[i, j]`` is -1, or the index c of cell (i, j)'s sub-grid ``fine[c, g, a, b]``
    at e_q = -6 + (i + a / m) h, ec_q = -6 + (j + b / m) h.
    """

    coarse: FloatArray
    cell_map: npt.NDArray[np.int64]
    fine: FloatArray
    n: int
    m: int
    # Flat memoryviews hand out Python floats fast, for the scalar path.
    coarse_flat: memoryview = field(init=False, repr=False)
    fine_flat: memoryview = field(init=False, repr=False)
    map_flat: memoryview = field(init=False, repr=False)
    # The array path: a row per cell of either level holding its four corners' three gains
    # (corner 00, 10, 01, 11, each ΔKp ΔKi ΔKd); coarse cell (i, j) at row i (n-1) + j,
    # fine cell (c, a, b) at (n-1)² + c m² + a m + b. One gather per point reads them all.
    cells: FloatArray = field(init=False, repr=False)
    map_flat_array: npt.NDArray[np.int64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "coarse_flat", self.coarse.ravel().data)
        object.__setattr__(self, "fine_flat", self.fine.ravel().data)
        object.__setattr__(self, "map_flat", self.cell_map.ravel().data)
        cells = np.ascontiguousarray(np.concatenate([_corners(self.coarse), *(
            _corners(f) for f in self.fine)]))
        cells.setflags(write=False)
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "map_flat_array", self.cell_map.ravel())

    @property
    def refined_cells(self) -> int:
        return int(self.fine.shape[0])

    @property
    def nbytes(self) -> int:
        return int(self.coarse.nbytes + self.fine.nbytes + self.cell_map.nbytes)


def _corners(grid: FloatArray) -> FloatArray:
    """(cells, 12): for each cell of a (3, p, q) node grid its corners 00, 10, 01, 11."""
    c = [grid[:, :-1, :-1], grid[:, 1:, :-1], grid[:, :-1, 1:], grid[:, 1:, 1:]]
    return np.concatenate([x.reshape(3, -1).T for x in c], axis=1)


def _span(v: FloatArray) -> FloatArray:
    s = v.max(axis=(1, 2)) - v.min(axis=(1, 2))
    return np.where(s > 0, s, 1.0)


@lru_cache(maxsize=16)
def query_table(
    kb: KnowledgeBase, n: int = COARSE_POINTS, m: int = REFINE, refine_tol: float = REFINE_TOL
) -> QueryTable:
    """Build (once per knowledge base; cached) the query table of ``kb``."""
    h = 2.0 * UNIVERSE / (n - 1)
    half = np.linspace(-UNIVERSE, UNIVERSE, 2 * n - 1)
    ee, cc = np.meshgrid(half, half, indexing="ij")
    probe = surface(kb, ee, cc)  # (3, 2n-1, 2n-1): the nodes and the half-step points
    coarse = np.ascontiguousarray(probe[:, ::2, ::2])
    est = np.empty_like(probe)
    est[:, ::2, ::2] = coarse
    est[:, 1::2, ::2] = 0.5 * (coarse[:, :-1] + coarse[:, 1:])
    est[:, :, 1::2] = 0.5 * (est[:, :, :-2:2] + est[:, :, 2::2])
    rel = (np.abs(est - probe) / _span(coarse)[:, None, None]).max(axis=0)
    cell_err = np.zeros((n - 1, n - 1))
    for a in range(3):
        for b in range(3):
            cell_err = np.maximum(cell_err, rel[a : a + 2 * n - 2 : 2, b : b + 2 * n - 2 : 2])
    ci, cj = np.nonzero(cell_err > refine_tol)
    cell_map = np.full((n - 1, n - 1), -1, dtype=np.int64)
    cell_map[ci, cj] = np.arange(ci.size)
    sub = np.arange(m + 1) / m
    fe = -UNIVERSE + (ci[:, None, None] + sub[None, :, None]) * h  # (K, m+1, 1)
    fc = -UNIVERSE + (cj[:, None, None] + sub[None, None, :]) * h  # (K, 1, m+1)
    fine = np.ascontiguousarray(surface(kb, fe, fc).transpose(1, 0, 2, 3))  # (K, 3, m+1, m+1)
    for arr in (coarse, cell_map, fine):
        arr.setflags(write=False)
    return QueryTable(coarse, cell_map, fine, n, m)


def lookup(table: QueryTable, e_q: float, ec_q: float) -> tuple[float, float, float]:
    """(ΔKp, ΔKi, ΔKd) at one point by bilinear interpolation (inputs clipped to [-6, 6])."""
    n1 = table.n - 1
    h = 2.0 * UNIVERSE / n1
    u = (min(max(e_q, -UNIVERSE), UNIVERSE) + UNIVERSE) / h
    v = (min(max(ec_q, -UNIVERSE), UNIVERSE) + UNIVERSE) / h
    i = min(int(u), n1 - 1)
    j = min(int(v), n1 - 1)
    fu = u - i
    fv = v - j
    c = table.map_flat[i * n1 + j]
    if c < 0:
        vals = table.coarse_flat
        stride, base, step = table.n, i * table.n + j, table.n * table.n
    else:
        m = table.m
        fu *= m
        fv *= m
        a = min(int(fu), m - 1)
        b = min(int(fv), m - 1)
        fu -= a
        fv -= b
        vals = table.fine_flat
        stride = m + 1
        step = stride * stride
        base = c * 3 * step + a * stride + b
    w00 = (1.0 - fu) * (1.0 - fv)
    w10 = fu * (1.0 - fv)
    w01 = (1.0 - fu) * fv
    w11 = fu * fv
    res = []
    for g in range(3):
        k = base + g * step
        res.append(w00 * vals[k] + w10 * vals[k + stride] + w01 * vals[k + 1]
                   + w11 * vals[k + stride + 1])
    return res[0], res[1], res[2]


def lookup_array(table: QueryTable, e_q: npt.ArrayLike, ec_q: npt.ArrayLike) -> FloatArray:
    """``lookup`` over numpy arrays: returns shape (3, *broadcast shape)."""
    u, v = np.broadcast_arrays(np.asarray(e_q, float), np.asarray(ec_q, float))
    shape = u.shape
    return lookup_flat(table, u.ravel(), v.ravel()).reshape((3, *shape))


def lookup_flat(table: QueryTable, e_q: FloatArray, ec_q: FloatArray) -> FloatArray:
    """``lookup`` over 1-D arrays: shape (3, N), rows ΔKp, ΔKi, ΔKd.

    The same expressions as ``lookup`` in the same order (the same floats); one gather of
    cell rows (``QueryTable.cells``) per point.
    """
    n, m = table.n, table.m
    n1 = n - 1
    h = 2.0 * UNIVERSE / n1
    # np.clip: the same floats as min(max(x, -6), 6), and faster than a maximum with a
    # scalar bound
    u = (np.clip(e_q, -UNIVERSE, UNIVERSE) + UNIVERSE) / h
    v = (np.clip(ec_q, -UNIVERSE, UNIVERSE) + UNIVERSE) / h
    i = np.minimum(u.astype(np.int64), n1 - 1)
    j = np.minimum(v.astype(np.int64), n1 - 1)
    fu = u - i
    fv = v - j
    row = i * n1 + j
    c = table.map_flat_array.take(row)
    r = np.flatnonzero(c >= 0)
    if r.size:
        fu_f = fu[r] * m
        fv_f = fv[r] * m
        a = np.minimum(fu_f.astype(np.int64), m - 1)
        b = np.minimum(fv_f.astype(np.int64), m - 1)
        fu[r] = fu_f - a
        fv[r] = fv_f - b
        row[r] = n1 * n1 + c[r] * (m * m) + a * m + b
    gu = 1.0 - fu
    gv = 1.0 - fv
    w00, w10, w01, w11 = gu * gv, fu * gv, gu * fv, fu * fv
    corners = table.cells.take(row, axis=0).T  # (12, N), strided rows
    out = np.empty((3, u.size))
    for g in range(3):
        out[g] = (w00 * corners[g] + w10 * corners[3 + g] + w01 * corners[6 + g]
                  + w11 * corners[9 + g])
    return out

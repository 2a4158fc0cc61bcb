"""Mamdani inference of the fuzzy PID: the reference and an exact fast form of it.

For quantised inputs (e_q, ec_q) in [-6, 6] the inference is:

* rule strength ``w = min(mu_E(e_q), mu_EC(ec_q))`` for each of the 49 (EC, E) pairs;
* implication by ``min`` (each consequent set clipped at ``w``), aggregation by ``max``;
  so each output set s is clipped at its *level* ``L_s``, the max strength of the rules
  that conclude s;
* the centroid ``sum(y * mu(y)) / sum(mu(y))`` over ``n_points`` equally spaced output
  points on [-6, 6] (1201 by default, a 0.01 step, the way MATLAB's evalfis samples its
  output universe rather than only the 13 integer points).

``infer_many`` computes this literally, sample by sample (the reference). ``surface``
computes the same sums in closed form: between two neighbouring output peaks the
aggregate ``max(min(L_a, 1 - t), min(L_b, t))`` is at most four linear pieces, and a sum
of a linear function over consecutive sample indices is an arithmetic series. It agrees
with ``infer_many`` to rounding (about 1e-13) and is what the query table is built with.

``ExactInference`` is the online form for one point at a time (``fuzzy_pid.infer``): the
same literal min/max/centroid as ``infer_many``, with everything that does not depend on
the inputs computed once: the output sets sampled on the 1201 points, each gain's rule ->
consequent-set mask, and each input set's two sides as lines ``a + b x``. A call is then a
handful of vectorised operations on arrays of 7, 49 and 3 x 7 x 1201 numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from .fuzzy_rules import UNIVERSE, FuzzyConfigError, Memberships, RuleTable, TriangleSets

OUTPUT_POINTS = 1201

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class KnowledgeBase:
    """What the inference depends on: rules, memberships and the output sampling."""

    rules: RuleTable
    sets: Memberships = field(default_factory=Memberships)
    n_points: int = OUTPUT_POINTS

    def __post_init__(self) -> None:
        if self.n_points < OUTPUT_POINTS:
            raise FuzzyConfigError(
                f"output_points is {self.n_points}; the centroid needs at least "
                f"{OUTPUT_POINTS} points on [-6, 6]"
            )


def _flat_inputs(
    e_q: npt.ArrayLike, ec_q: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, tuple[int, ...]]:
    e, ec = np.broadcast_arrays(np.asarray(e_q, float), np.asarray(ec_q, float))
    return (
        np.clip(e.ravel(), -UNIVERSE, UNIVERSE),
        np.clip(ec.ravel(), -UNIVERSE, UNIVERSE),
        e.shape,
    )


def levels(kb: KnowledgeBase, e: FloatArray, ec: FloatArray) -> FloatArray:
    """Clip level of every output set: shape (3 gains, points, 7 sets)."""
    w = np.minimum(kb.sets.ec.grades(ec).T[:, :, None], kb.sets.e.grades(e).T[:, None])
    w = w.reshape(w.shape[0], 49)  # rule index = 7 * EC + E, as RuleTable.indices.ravel()
    out = np.zeros((3, e.size, 7))
    for g in range(3):
        consequent = kb.rules.indices[g].ravel()
        for s in range(7):
            hit = np.flatnonzero(consequent == s)
            if hit.size:
                out[g, :, s] = w[:, hit].max(axis=1)
    return out


def infer_many(kb: KnowledgeBase, e_q: npt.ArrayLike, ec_q: npt.ArrayLike) -> FloatArray:
    """Reference Mamdani inference, sample by sample over the output universe.

    Parameters
    ----------
    kb : the rules and memberships.
    e_q, ec_q : quantised error and error rate (broadcast together; clipped to [-6, 6]).

    Returns
    -------
    Array of shape (3, *shape): ΔKp, ΔKi, ΔKd on the quantised output universe [-6, 6],
    before any scaling.
    """
    e, ec, shape = _flat_inputs(e_q, ec_q)
    y = np.linspace(-UNIVERSE, UNIVERSE, kb.n_points)
    mu_out = kb.sets.out.grades(y)  # (7 sets, n_points)
    out = np.empty((3, e.size))
    chunk = max(1, 2_000_000 // (7 * kb.n_points))  # keeps the 3-D intermediate small
    for start in range(0, e.size, chunk):
        sl = slice(start, start + chunk)
        lv = levels(kb, e[sl], ec[sl])
        for g in range(3):
            agg = np.minimum(lv[g][:, :, None], mu_out[None]).max(axis=1)
            out[g, sl] = (agg @ y) / agg.sum(axis=1)
    return out.reshape((3, *shape))


def _series(
    k0: FloatArray, k1: FloatArray, a: FloatArray | float, b: FloatArray | float, d: float
) -> tuple[FloatArray, FloatArray]:
    """Sums of v_k = a + b k and of y_k v_k (y_k = -6 + k d) over integers k0 <= k < k1."""
    k1 = np.maximum(k1, k0)
    s_k = (k1 * (k1 - 1) - k0 * (k0 - 1)) / 2.0
    s_kk = ((k1 - 1) * k1 * (2 * k1 - 1) - (k0 - 1) * k0 * (2 * k0 - 1)) / 6.0
    s0 = a * (k1 - k0) + b * s_k
    s1 = -UNIVERSE * s0 + d * (a * s_k + b * s_kk)
    return s0, s1


def _centroids(peaks: tuple[float, ...], n_points: int, lv: FloatArray) -> FloatArray:
    """Closed-form discrete centroid for clip levels ``lv`` of shape (points, 7)."""
    d = 2.0 * UNIVERSE / (n_points - 1)

    def first_index(y: FloatArray | float) -> FloatArray:
        # The first sample index k with y_k >= y; the tolerance keeps a sample that lies
        # on a breakpoint in exactly one piece.
        return np.ceil((np.asarray(y) + UNIVERSE) / d - 1e-9) * np.ones(lv.shape[0])

    # Left of the NB peak only NB is nonzero (it saturates): the aggregate is L_NB.
    s0, s1 = _series(first_index(-UNIVERSE), first_index(peaks[0]), lv[:, 0], 0.0, d)
    for m in range(6):
        la, lb = lv[:, m], lv[:, m + 1]
        p, width = peaks[m], peaks[m + 1] - peaks[m]
        # On t in [0, 1] between the peaks: max(min(la, 1 - t), min(lb, t)); the falling
        # part wins before t_x, the rising part after.
        t_x = np.where((la >= 0.5) & (lb >= 0.5), 0.5, np.where(la <= lb, la, 1.0 - lb))
        bounds = (0.0, np.minimum(t_x, 1.0 - la), t_x, np.maximum(t_x, lb), 1.0)
        ks = [first_index(p + width * t) for t in bounds]
        c0, c1 = (-UNIVERSE - p) / width, d / width  # t_k = c0 + c1 k
        pieces: tuple[tuple[FloatArray | float, float], ...] = (
            (la, 0.0), (1.0 - c0, -c1), (c0, c1), (lb, 0.0))
        for q, (a, b) in enumerate(pieces):
            t0, t1 = _series(ks[q], ks[q + 1], a, b, d)
            s0 = s0 + t0
            s1 = s1 + t1
    t0, t1 = _series(first_index(peaks[6]), first_index(UNIVERSE) + 1.0, lv[:, 6], 0.0, d)
    return (s1 + t1) / (s0 + t0)


def surface(kb: KnowledgeBase, e_q: npt.ArrayLike, ec_q: npt.ArrayLike) -> FloatArray:
    """The same numbers as ``infer_many``, computed in closed form (much faster)."""
    e, ec, shape = _flat_inputs(e_q, ec_q)
    out = np.empty((3, e.size))
    chunk = 16384  # fits the temporaries in cache; measured fastest
    for start in range(0, e.size, chunk):
        sl = slice(start, start + chunk)
        lv = levels(kb, e[sl], ec[sl])
        for g in range(3):
            out[g, sl] = _centroids(kb.sets.out.peaks, kb.n_points, lv[g])
    return out.reshape((3, *shape))


def _sides(sets: TriangleSets) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Each set's rising and falling side as lines a + b x (a saturating side is a=1, b=0),
    so that grade(x) = clip(min(a_r + b_r x, a_f + b_f x), 0, 1), as ``TriangleSets.grades``.
    """
    a_r, b_r, a_f, b_f = (np.empty(7) for _ in range(4))
    for i, ((left, right), peak) in enumerate(zip(sets.feet(), sets.peaks, strict=True)):
        if np.isinf(left):
            a_r[i], b_r[i] = 1.0, 0.0
        else:
            a_r[i], b_r[i] = -left / (peak - left), 1.0 / (peak - left)
        if np.isinf(right):
            a_f[i], b_f[i] = 1.0, 0.0
        else:
            a_f[i], b_f[i] = right / (right - peak), -1.0 / (right - peak)
    return a_r, b_r, a_f, b_f


class ExactInference:
    """Mamdani inference at one point, literally as ``infer_many`` computes it, fast.

    ``ExactInference(kb)(e_q, ec_q)`` returns (ΔKp, ΔKi, ΔKd) on [-6, 6], unscaled.
    """

    def __init__(self, kb: KnowledgeBase) -> None:
        self.kb = kb
        self.y = np.linspace(-UNIVERSE, UNIVERSE, kb.n_points)
        self.mu_out = kb.sets.out.grades(self.y)  # (7 sets, n_points)
        # mask[g, s, r] = 1 where rule r (= 7 EC + E) of gain g concludes set s
        idx = kb.rules.indices.reshape(3, 49)
        self.mask = (idx[:, None, :] == np.arange(7)[None, :, None]).astype(np.float64)
        self.e_sides = _sides(kb.sets.e)
        self.ec_sides = _sides(kb.sets.ec)
        self._agg = np.empty((3, 7, kb.n_points))

    @staticmethod
    def _grades(sides: tuple[FloatArray, ...], x: float) -> FloatArray:
        a_r, b_r, a_f, b_f = sides
        g: FloatArray = np.minimum(a_r + b_r * x, a_f + b_f * x)
        return np.clip(g, 0.0, 1.0, out=g)

    def __call__(self, e_q: float, ec_q: float) -> tuple[float, float, float]:
        e = min(max(float(e_q), -UNIVERSE), UNIVERSE)
        ec = min(max(float(ec_q), -UNIVERSE), UNIVERSE)
        w = np.minimum.outer(self._grades(self.ec_sides, ec), self._grades(self.e_sides, e))
        # rule strengths are >= 0, so the max over a 0/1 mask is the max over the rules
        # that conclude each set: the clip level of every output set, (3, 7)
        lv = (self.mask * w.reshape(1, 1, 49)).max(axis=2)
        agg = np.minimum(lv[:, :, None], self.mu_out[None], out=self._agg).max(axis=1)
        out = (agg @ self.y) / agg.sum(axis=1)
        return float(out[0]), float(out[1]), float(out[2])


@lru_cache(maxsize=16)
def exact_inference(kb: KnowledgeBase) -> ExactInference:
    """The ``ExactInference`` of ``kb``, built once per knowledge base."""
    return ExactInference(kb)

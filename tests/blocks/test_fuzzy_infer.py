"""The Mamdani inference (reference and closed form) and the query table."""

from __future__ import annotations

import numpy as np
import pytest

from plc_runtime.blocks.fuzzy_infer import KnowledgeBase, infer_many, surface
from plc_runtime.blocks.fuzzy_pid import infer
from plc_runtime.blocks.fuzzy_rules import (
    CLASSIC_RULES,
    PAPER_RULES,
    FuzzyConfigError,
    Memberships,
    TriangleSets,
)
from plc_runtime.blocks.fuzzy_table import lookup, lookup_array, query_table

PEAKS = [-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0]


def tri(x: np.ndarray | float, k: int) -> np.ndarray:
    """Set k (0 = NB) of the paper's partition, written out with np.interp."""
    xs = [-8.0, *PEAKS, 8.0]  # padding beyond the universe makes NB and PB saturate
    ys = [0.0] * 9
    ys[k + 1] = 1.0
    if k == 0:
        ys[0] = 1.0
    if k == 6:
        ys[8] = 1.0
    return np.interp(x, xs, ys)


def brute_mamdani(rules: np.ndarray, e: float, ec: float) -> list[float]:
    """Independent Mamdani: loop over the 49 rules, clip, max, centroid on 1201 points."""
    e, ec = min(max(e, -6.0), 6.0), min(max(ec, -6.0), 6.0)
    y = np.linspace(-6.0, 6.0, 1201)
    res = []
    for g in range(3):
        agg = np.zeros_like(y)
        for i in range(7):  # EC set
            for j in range(7):  # E set
                w = min(float(tri(e, j)), float(tri(ec, i)))
                if w > 0.0:
                    agg = np.maximum(agg, np.minimum(w, tri(y, int(rules[g, i, j]))))
        res.append(float((agg * y).sum() / agg.sum()))
    return res


POINTS = [(0.0, 0.0), (1.0, 0.0), (6.0, -6.0), (-6.0, 6.0), (2.5, -3.7), (-0.3, 0.01),
          (5.95, -5.95), (-9.0, 12.0), (3.0, -2.0), (-1.0, -1.0), (4.2, 5.9)]


@pytest.mark.parametrize(("e", "ec"), POINTS)
def test_infer_equals_brute_force(e: float, ec: float) -> None:
    np.testing.assert_allclose(infer(e, ec), brute_mamdani(PAPER_RULES.indices, e, ec),
                               rtol=0, atol=1e-9)


def test_infer_random_points_and_classic_rules() -> None:
    rng = np.random.default_rng(5)
    kb = KnowledgeBase(CLASSIC_RULES)
    for e, ec in rng.uniform(-6.5, 6.5, size=(25, 2)):
        np.testing.assert_allclose(infer(e, ec, kb), brute_mamdani(CLASSIC_RULES.indices, e, ec),
                                   rtol=0, atol=1e-9)


def test_exact_inference_equals_the_reference_on_other_memberships() -> None:
    """The precomputed online form against ``infer_many`` where the input sets are not the
    paper's partition (uneven peaks, own half-widths: overlaps and gaps)."""
    from plc_runtime.blocks.fuzzy_rules import Memberships, TriangleSets

    sets = Memberships(
        e=TriangleSets(peaks=(-6.0, -3.5, -1.0, 0.0, 0.5, 3.0, 6.0),
                       half_widths=(1.0, 3.0, 0.7, 1.5, 2.5, 1.0, 2.0)),
        ec=TriangleSets(peaks=(-5.0, -4.0, -2.0, 0.0, 2.0, 4.0, 5.5)),
    )
    kb = KnowledgeBase(CLASSIC_RULES, sets)
    rng = np.random.default_rng(11)
    pts = rng.uniform(-7.0, 7.0, size=(60, 2))
    ref = infer_many(kb, pts[:, 0], pts[:, 1])
    for k, (e, ec) in enumerate(pts):
        got = infer(e, ec, kb)
        if np.isnan(ref[:, k]).any():  # a point no rule covers (a gap between the sets)
            assert np.isnan(got).all() or np.allclose(got, ref[:, k], equal_nan=True)
            continue
        np.testing.assert_allclose(got, ref[:, k], rtol=0, atol=1e-9)


def test_infer_by_hand() -> None:
    # (0, 0): only rule (ZO, ZO) fires, fully: "0, 0, NS" -> centroids 0, 0, -2.
    np.testing.assert_allclose(infer(0.0, 0.0), (0.0, 0.0, -2.0), atol=1e-12)
    # (1, 0): rules (EC ZO, E ZO) and (EC ZO, E PS) fire at 0.5: "0,0,NS" and "NS,PS,0".
    # The two clipped triangles are mirror images about their midpoint.
    np.testing.assert_allclose(infer(1.0, 0.0), (-1.0, 1.0, -1.0), atol=1e-12)
    # (6, -6): only (EC NB, E PB) = "0, 0, PB": ΔKd is the centroid of the PB ramp on
    # [4, 6]; sampled every 0.01 that is sum(y (y-4)/2) / sum((y-4)/2) over y = 4..6.
    y = 4.0 + 0.01 * np.arange(201)
    dkd = float((y * (y - 4.0)).sum() / (y - 4.0).sum())
    np.testing.assert_allclose(infer(6.0, -6.0), (0.0, 0.0, dkd), atol=1e-12)
    assert abs(dkd - 16.0 / 3.0) < 0.01  # the continuous centroid 4 + 2·2/3


def test_surface_equals_reference() -> None:
    rng = np.random.default_rng(0)
    e = np.r_[rng.uniform(-6, 6, 3000), np.arange(-6, 7), rng.integers(-6, 7, 200) + 0.5]
    ec = np.r_[rng.uniform(-6, 6, 3000), np.arange(6, -7, -1), rng.uniform(-6, 6, 200)]
    for rules in (PAPER_RULES, CLASSIC_RULES):
        kb = KnowledgeBase(rules)
        np.testing.assert_allclose(surface(kb, e, ec), infer_many(kb, e, ec), rtol=0, atol=1e-10)


def dense_points() -> tuple[np.ndarray, np.ndarray]:
    """A lattice not aligned with the table, plus points crowded round the peak crossings,
    where the surface is steepest."""
    g = np.linspace(-6.0, 6.0, 127)
    ee, cc = np.meshgrid(g, g, indexing="ij")
    rng = np.random.default_rng(11)
    corners = rng.integers(-3, 4, size=(2, 6000)) * 2.0
    near = np.clip(corners + rng.uniform(-0.25, 0.25, size=(2, 6000)), -6, 6)
    return np.r_[ee.ravel(), near[0]], np.r_[cc.ravel(), near[1]]


CUSTOM_SETS = Memberships(e=TriangleSets(peaks=(-6, -3, -1, 0, 1, 3, 6)),
                          ec=TriangleSets(half_widths=(3.0,) * 7),
                          out=TriangleSets(peaks=(-6, -3.5, -1, 0, 1.2, 3, 6)))


@pytest.mark.parametrize(
    "kb",
    [KnowledgeBase(PAPER_RULES), KnowledgeBase(CLASSIC_RULES),
     KnowledgeBase(PAPER_RULES, CUSTOM_SETS)],
    ids=["paper", "classic", "custom-sets"],
)
def test_table_within_half_percent_of_span(kb: KnowledgeBase) -> None:
    e, ec = dense_points()
    ref = infer_many(kb, e, ec)
    got = lookup_array(query_table(kb), e, ec)
    span = ref.max(axis=1) - ref.min(axis=1)
    assert (span > 9.0).all()
    rel = np.abs(got - ref).max(axis=1) / span
    assert (rel <= 0.005).all(), rel


def test_table_exact_on_its_nodes() -> None:
    kb = KnowledgeBase(PAPER_RULES)
    nodes = np.linspace(-6, 6, 121)[::7]
    ee, cc = np.meshgrid(nodes, nodes, indexing="ij")
    np.testing.assert_allclose(lookup_array(query_table(kb), ee, cc), infer_many(kb, ee, cc),
                               atol=1e-9)


def test_scalar_lookup_equals_array_lookup() -> None:
    table = query_table(KnowledgeBase(PAPER_RULES))
    rng = np.random.default_rng(3)
    e = np.r_[rng.uniform(-7, 7, 2000), 6.0, -6.0, 5.97]
    ec = np.r_[rng.uniform(-7, 7, 2000), 6.0, -6.0, -5.96]
    arr = lookup_array(table, e, ec)
    one = np.array([lookup(table, float(a), float(b)) for a, b in zip(e, ec, strict=True)]).T
    assert (arr == one).all()  # the same expressions, the same floats
    assert table.refined_cells > 0  # the points above visit refined cells too


def test_tables_are_shared_per_knowledge_base() -> None:
    assert query_table(KnowledgeBase(PAPER_RULES)) is query_table(KnowledgeBase(PAPER_RULES))


def test_too_few_output_points_refused() -> None:
    with pytest.raises(FuzzyConfigError, match="at least 1201"):
        KnowledgeBase(PAPER_RULES, n_points=101)

r"""Tests of the grains subpackage: exact union geometry, grain shapes, populations A-D, check_grain.

Independent oracles used here
-----------------------------
* the lens formula for two disks (closed form, derived in :func:`lens_area`);
* vertical-slice quadrature: at abscissa ``x`` the union of disks is a union of
  intervals in ``y``, whose length and first/second ``y`` moments are exact; the
  remaining 1-D integral over ``x`` is done by :mod:`scipy.integrate` on pieces cut
  at every disk edge and every circle-circle crossing. It shares nothing with the
  boundary-arc / Green's-theorem method under test.
"""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, quad_vec

from granular.errors import GranularError
from granular.grains import (GRAIN_CLASSES, Cluster, Dimer, Disk, Grain, RigidChain, boundary_arcs,
                             dimer_population, sum_properties, union_properties)
from granular.testing.grains import check_grain

HYPO = settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])


# ====================================================================== oracles
def lens_area(r1: float, r2: float, d: float) -> float:
    r"""Area of the intersection ("lens") of two disks of radii ``r1, r2``, centres ``d`` apart.

    For :math:`|r_1 - r_2| < d < r_1 + r_2` the circles cross at two points
    :math:`\pm h` off the line of centres. Seen from centre :math:`k` the crossing
    points lie at the half-angle :math:`\alpha_k` with (law of cosines)

    .. math:: \cos\alpha_1 = \frac{d^2 + r_1^2 - r_2^2}{2 d r_1}, \qquad
              \cos\alpha_2 = \frac{d^2 + r_2^2 - r_1^2}{2 d r_2}.

    The lens is the sector of disk 1 of opening :math:`2\alpha_1` (area
    :math:`r_1^2 \alpha_1`) plus the sector of disk 2 (:math:`r_2^2 \alpha_2`) minus
    the kite they both contain, with vertices at the two centres and the two
    crossing points. The kite is two copies of the triangle with sides
    :math:`r_1, r_2, d`, whose area by Heron's formula is
    :math:`K = \frac14 \sqrt{(-d + r_1 + r_2)(d + r_1 - r_2)(d - r_1 + r_2)(d + r_1 + r_2)}`, so

    .. math:: A_{lens} = r_1^2 \alpha_1 + r_2^2 \alpha_2
              - \tfrac12 \sqrt{(-d + r_1 + r_2)(d + r_1 - r_2)(d - r_1 + r_2)(d + r_1 + r_2)}.

    (If a centre lies inside the lens, :math:`\alpha_k > \pi/2` and the signed
    triangle areas still add up, so the formula holds.)
    """
    a1 = math.acos((d * d + (r1 - r2) * (r1 + r2)) / (2 * d * r1))
    a2 = math.acos((d * d + (r2 - r1) * (r2 + r1)) / (2 * d * r2))
    heron = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)
    return r1 * r1 * a1 + r2 * r2 * a2 - 0.5 * math.sqrt(heron)


def _slice_moments(x: float, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``[L, x L, int y dy, x^2 L + int y^2 dy]`` over the union of the chords at abscissa ``x``."""
    h2 = r**2 - (x - c[:, 0]) ** 2
    on = h2 > 0
    if not on.any():
        return np.zeros(4)
    h = np.sqrt(h2[on])
    lo, hi = c[on, 1] - h, c[on, 1] + h
    order = np.argsort(lo)
    merged = []
    for a, b in zip(lo[order], hi[order]):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    m = np.array(merged)
    length = np.sum(m[:, 1] - m[:, 0])
    sy = np.sum(m[:, 1] ** 2 - m[:, 0] ** 2) / 2
    syy = np.sum(m[:, 1] ** 3 - m[:, 0] ** 3) / 3
    return np.array([length, x * length, sy, x * x * length + syy])


def slice_oracle(centers, radii):
    """(area, centroid, second moment about the centroid) of the union by vertical-slice quadrature."""
    c, r = np.asarray(centers, float), np.asarray(radii, float)
    cuts = list(c[:, 0] - r) + list(c[:, 0] + r)
    for i in range(len(r)):
        for j in range(i + 1, len(r)):
            v = c[j] - c[i]
            d = math.hypot(*v)
            if abs(r[i] - r[j]) < d < r[i] + r[j]:
                a = (d * d + (r[i] - r[j]) * (r[i] + r[j])) / (2 * d)
                h = math.sqrt(max(r[i] ** 2 - a * a, 0.0))
                cuts += [c[i, 0] + a * v[0] / d - h * v[1] / d, c[i, 0] + a * v[0] / d + h * v[1] / d]
    cuts = np.unique(cuts)
    total = np.zeros(4)
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a > 1e-14:
            total += quad_vec(lambda x: _slice_moments(x, c, r), a, b, epsabs=1e-14, epsrel=1e-12)[0]
    area, mx, my, j0 = total
    cen = np.array([mx, my]) / area
    return area, cen, j0 - area * cen @ cen


# ====================================================================== strategies
@st.composite
def clusters(draw, max_sites=6):
    m = draw(st.integers(1, max_sites))
    coord = st.floats(-2.0, 2.0, allow_nan=False)
    centers = np.array([[draw(coord), draw(coord)] for _ in range(m)])
    radii = np.array([draw(st.floats(0.1, 1.5)) for _ in range(m)])
    return centers, radii


def rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


# ====================================================================== geometry: two disks
@pytest.mark.parametrize("r1, r2, d", [
    (0.5, 0.5, 0.5),    # the paper's dimer e = sigma/2
    (0.5, 0.5, 0.05),   # almost a disk
    (0.5, 0.5, 0.99),   # almost touching
    (1.0, 0.5, 1.2),    # unequal
    (1.0, 0.4, 0.7),    # small centre inside the big disk: alpha_2 > pi/2
    (0.3, 1.1, 1.0),
])
def test_union_area_of_two_disks_is_sum_minus_lens(r1, r2, d):
    p = union_properties([[0.0, 0.0], [d, 0.0]], [r1, r2])
    exact = math.pi * (r1**2 + r2**2) - lens_area(r1, r2, d)
    assert p.area == pytest.approx(exact, rel=1e-13)
    # and the naive sum differs from it by exactly the lens
    s = sum_properties([[0.0, 0.0], [d, 0.0]], [r1, r2])
    assert s.area - p.area == pytest.approx(lens_area(r1, r2, d), rel=1e-12)


@pytest.mark.parametrize("elongation", [0.1, 0.5, 0.8, 0.999])
def test_sum_model_dimer_exceeds_exact_by_the_lens(elongation):
    exact, naive = Dimer(elongation), Dimer(elongation, mass_model="sum")
    assert naive.area - exact.area == pytest.approx(lens_area(0.5, 0.5, elongation), rel=1e-12)
    assert naive.shape_area == pytest.approx(exact.area, rel=1e-14)    # the shape itself is the same


@pytest.mark.parametrize("elongation", [0.05, 0.3, 0.5, 0.75, 0.95])
def test_second_moment_of_symmetric_dimer_against_quadrature(elongation):
    r"""Symmetric dimer, centres at :math:`\pm e/2`: its half-height at :math:`x \ge 0` is
    :math:`Y(x) = \sqrt{r^2 - (x - e/2)^2}` (the nearer disk) for :math:`e < 2r`, so

    .. math:: A = 4 \int_0^{e/2 + r} Y\, dx, \qquad
              J = 4 \int_0^{e/2 + r} \big( x^2 Y + Y^3 / 3 \big)\, dx

    (the centroid is the origin by symmetry)."""
    r, h = 0.5, elongation / 2

    def Y(x):
        return math.sqrt(max(r * r - (x - h) ** 2, 0.0))

    kw = dict(points=[h], epsabs=1e-14, epsrel=1e-13, limit=200)
    area = 4 * quad(Y, 0.0, h + r, **kw)[0]
    second = 4 * quad(lambda x: x * x * Y(x) + Y(x) ** 3 / 3, 0.0, h + r, **kw)[0]
    p = union_properties([[-h, 0.0], [h, 0.0]], [r, r])
    assert p.area == pytest.approx(area, rel=1e-11)
    assert p.second_moment == pytest.approx(second, rel=1e-11)
    g = Dimer(elongation, mass=2.0)
    assert g.inertia == pytest.approx(2.0 * second / area, rel=1e-11)


def ring(n=8, radius=2.0, r=0.9):
    t = 2 * np.pi * np.arange(n) / n
    return np.c_[radius * np.cos(t), radius * np.sin(t)], np.full(n, r)


@pytest.mark.parametrize("case", range(10))
def test_union_matches_slice_quadrature(case):
    """Random clusters (seeded), plus a ring of disks enclosing a hole (case 0)."""
    if case == 0:
        c, r = ring()
    else:
        g = np.random.default_rng(case)
        m = int(g.integers(2, 7))
        c, r = g.uniform(-1.5, 1.5, (m, 2)), g.uniform(0.2, 1.2, m)
    area, cen, second = slice_oracle(c, r)
    p = union_properties(c, r)
    assert p.area == pytest.approx(area, rel=1e-10)
    np.testing.assert_allclose(p.centroid, cen, rtol=0, atol=1e-10)
    assert p.second_moment == pytest.approx(second, rel=1e-10)


def test_ring_with_hole_has_less_area_than_its_outline():
    c, r = ring()
    full = union_properties(np.vstack([c, [[0.0, 0.0]]]), np.append(r, 1.5))   # plug the hole
    assert union_properties(c, r).area < full.area


# ====================================================================== geometry: special cases
def test_disk_fully_inside_another_changes_nothing():
    big = union_properties([[0.0, 0.0]], [1.0])
    for inner in ([[0.0, 0.0], [0.2, -0.1]], [[0.0, 0.0], [0.7, 0.0]]):   # inside; internally tangent
        p = union_properties(inner, [1.0, 0.3])
        assert p.area == pytest.approx(big.area, rel=1e-14)
        assert p.second_moment == pytest.approx(big.second_moment, rel=1e-14)
        np.testing.assert_allclose(p.centroid, [0.0, 0.0], atol=1e-15)
    # the inner disk listed first: same answer
    q = union_properties([[0.2, -0.1], [0.0, 0.0]], [0.3, 1.0])
    assert q.area == pytest.approx(big.area, rel=1e-14)
    g = Cluster([[0.2, -0.1], [0.0, 0.0]], diameters=[0.6, 2.0])
    assert g.area == pytest.approx(math.pi, rel=1e-14)
    np.testing.assert_allclose(g.offsets, [[0.2, -0.1], [0.0, 0.0]], atol=1e-15)


@pytest.mark.parametrize("offset", [1e-9, 1e-7, 1e-4])
def test_nearly_coincident_disks_keep_their_small_extra_area(offset):
    r"""Two disks of radius r, centres d << r apart: the union exceeds one disk by
    :math:`\pi r^2 - A_{lens} = 2 r^2 \arcsin\frac{d}{2r} + \frac d2 \sqrt{4r^2 - d^2} \approx 2 r d`
    (a regression test: with :math:`r_i^2 - r_j^2` computed naively, :math:`d^2` is lost against
    :math:`r^2` and half of this extra area disappears)."""
    r, d = 0.109375, offset * 0.109375
    extra = 2 * r * r * math.asin(d / (2 * r)) + d / 2 * math.sqrt(4 * r * r - d * d)
    for theta in (0.0, 0.7, 2.0):
        c = np.array([[0.0, 0.0], [d * math.cos(theta), d * math.sin(theta)]])
        p = union_properties(c, [r, r])
        assert p.area - math.pi * r * r == pytest.approx(extra, rel=1e-5)


def test_identical_disks_count_once():
    p = union_properties([[1.0, 2.0]] * 3, [0.5] * 3)
    assert p.area == pytest.approx(math.pi / 4, rel=1e-14)
    assert p.second_moment == pytest.approx(math.pi * 0.5**4 / 2, rel=1e-14)
    idx, _, _ = boundary_arcs([[1.0, 2.0]] * 3, [0.5] * 3)
    assert idx.tolist() == [0]


@pytest.mark.parametrize("d1, d2, gap", [(1.0, 1.0, 0.0), (1.0, 1.0, 0.3), (1.0, 0.4, 0.0), (0.7, 1.3, 2.0)])
def test_tangent_or_disjoint_dimer_area_is_the_sum(d1, d2, gap):
    e = (d1 + d2) / 2 + gap
    exact, naive = Dimer(e, d1, d2), Dimer(e, d1, d2, mass_model="sum")
    assert exact.area == pytest.approx(math.pi * (d1**2 + d2**2) / 4, rel=1e-14)
    assert exact.inertia == pytest.approx(naive.inertia, rel=1e-13)
    np.testing.assert_allclose(exact.offsets, naive.offsets, atol=1e-14)
    check_grain(exact)


def test_full_circle_has_closed_form_values():
    p = union_properties([[3.0, -2.0]], [0.7])
    assert p.area == pytest.approx(math.pi * 0.49, rel=1e-15)
    assert p.second_moment == pytest.approx(math.pi * 0.7**4 / 2, rel=1e-14)
    assert p.centroid.tolist() == [3.0, -2.0]
    assert p.radius_of_gyration == pytest.approx(0.7 / math.sqrt(2), rel=1e-14)


@pytest.mark.parametrize("bad, name", [
    (dict(centers=[[0.0, 0.0]], radii=[-1.0]), "radii"),
    (dict(centers=[[0.0, 0.0]], radii=[0.0]), "radii"),
    (dict(centers=[[np.nan, 0.0]], radii=[1.0]), "centers"),
    (dict(centers=[[0.0, 0.0], [1.0, 0.0]], radii=[1.0]), "radii"),
    (dict(centers=[0.0, 0.0], radii=[1.0]), "centers"),
    (dict(centers=np.zeros((0, 2)), radii=[]), "centers"),
])
def test_geometry_rejects_bad_input(bad, name):
    for f in (union_properties, sum_properties, boundary_arcs):
        with pytest.raises(GranularError, match=name):
            f(**bad)


# ====================================================================== geometry: hypothesis
@HYPO
@given(clusters())
def test_area_between_largest_disk_and_sum(cl):
    c, r = cl
    p = union_properties(c, r)
    assert np.pi * r.max() ** 2 * (1 - 1e-12) <= p.area <= np.pi * np.sum(r**2) * (1 + 1e-12)
    # the union's density is pointwise <= the sum's, so J_union(c_u) <= J_union(c_s) <= J_sum(c_s)
    assert 0 < p.second_moment <= sum_properties(c, r).second_moment * (1 + 1e-9)


@HYPO
@given(clusters(), st.floats(-np.pi, np.pi), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
def test_rotation_invariance(cl, theta, px, py):
    c, r = cl
    pivot = np.array([px, py])
    R = rotation(theta)
    p, q = union_properties(c, r), union_properties((c - pivot) @ R.T + pivot, r)
    assert q.area == pytest.approx(p.area, rel=1e-10)
    assert q.second_moment == pytest.approx(p.second_moment, rel=1e-9)
    np.testing.assert_allclose(q.centroid, (p.centroid - pivot) @ R.T + pivot, rtol=0, atol=1e-9)


@HYPO
@given(clusters(), st.floats(-100.0, 100.0), st.floats(-100.0, 100.0))
def test_translation_invariance(cl, tx, ty):
    c, r = cl
    t = np.array([tx, ty])
    p, q = union_properties(c, r), union_properties(c + t, r)
    assert q.area == pytest.approx(p.area, rel=1e-10)
    assert q.second_moment == pytest.approx(p.second_moment, rel=1e-9)
    np.testing.assert_allclose(q.centroid, p.centroid + t, rtol=0, atol=1e-9 * (1 + abs(tx) + abs(ty)))
    g, h = Cluster(c, 2 * r), Cluster(c + t, 2 * r)
    np.testing.assert_allclose(h.offsets, g.offsets, rtol=0, atol=1e-9 * (1 + abs(tx) + abs(ty)))
    assert h.inertia == pytest.approx(g.inertia, rel=1e-9)


@settings(deadline=None, max_examples=12)
@given(clusters(max_sites=4))
def test_hypothesis_clusters_match_slice_quadrature(cl):
    c, r = cl
    area, cen, second = slice_oracle(c, r)
    p = union_properties(c, r)
    assert p.area == pytest.approx(area, rel=1e-9)
    np.testing.assert_allclose(p.centroid, cen, rtol=0, atol=1e-9)
    assert p.second_moment == pytest.approx(second, rel=1e-9)


@HYPO
@given(clusters(), st.sampled_from(["exact", "sum"]), st.floats(0.1, 10.0))
def test_check_grain_passes_on_random_clusters(cl, model, mass):
    c, r = cl
    check_grain(Cluster(c, 2 * r, mass_model=model, mass=mass))
    check_grain(Cluster(c, 2 * r, mass_model=model, density=mass))


# ====================================================================== shapes
SHIPPED = [
    Disk(),
    Disk(diameter=0.3, mass=5.0, material=2),
    Dimer(0.0),
    Dimer(0.5, mass=1e-3),
    Dimer(0.5, diameter=1.0, diameter2=0.6),
    Dimer(0.5, diameter=1.0, diameter2=0.6, mass_model="sum"),
    Dimer(1.0, diameter=1.0, diameter2=1.0),
    Dimer(3.0),
    RigidChain(diameters=1.0, spacing=0.5, n_sites=4),
    RigidChain(diameters=[1.0, 0.5, 0.8], spacing=[0.4, 0.6]),
    RigidChain(diameters=1.0, spacing=0.0, n_sites=3),
    Cluster.trimer(),
    Cluster.trimer(spacing=0.8, diameter=0.5, bond_angle=2.0, mass=2.0),
    Cluster([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], diameters=[1.0, 1.2, 0.8]),
    Cluster(ring()[0], diameters=1.8),
]


@pytest.mark.parametrize("grain", SHIPPED, ids=repr)
def test_check_grain_passes_on_every_shipped_shape(grain):
    check_grain(grain)


@pytest.mark.parametrize("grain", SHIPPED, ids=repr)
def test_repr_rebuilds_the_grain(grain):
    ns = dict(Disk=Disk, Dimer=Dimer, RigidChain=RigidChain, Cluster=Cluster)
    again = eval(repr(grain), ns)
    assert type(again) is type(grain)
    np.testing.assert_allclose(again.offsets, grain.offsets, atol=1e-11)
    np.testing.assert_allclose(again.radii, grain.radii, rtol=1e-12)
    assert again.mass == pytest.approx(grain.mass, rel=1e-11)
    assert again.inertia == pytest.approx(grain.inertia, rel=1e-10)
    assert again.material == grain.material and again.mass_model == grain.mass_model


@pytest.mark.parametrize("diameter, mass", [(1.0, 1.0), (2.0, 3.0), (1e-3, 1e-3)])
def test_disk_inertia_is_half_m_r_squared(diameter, mass):
    g = Disk(diameter=diameter, mass=mass)
    assert g.inertia == pytest.approx(mass * (diameter / 2) ** 2 / 2, rel=1e-14)
    assert g.offsets.tolist() == [[0.0, 0.0]]           # exactly zero: the State's all-disk fast path
    assert g.bounding_radius == diameter / 2
    h = Disk(diameter=diameter, density=2.0)
    assert h.mass == pytest.approx(2.0 * math.pi * diameter**2 / 4, rel=1e-14)
    assert h.inertia == pytest.approx(h.mass * diameter**2 / 8, rel=1e-14)


@pytest.mark.parametrize("kw", [dict(), dict(mass=1e-3), dict(density=3.0)])
def test_zero_elongation_dimer_is_a_disk(kw):
    d, g = Disk(**kw), Dimer(0.0, **kw)
    assert g.n_sites == 2
    assert g.offsets.tolist() == [[0.0, 0.0], [0.0, 0.0]]
    for attr in ("area", "mass", "inertia", "bounding_radius", "shape_area"):
        assert getattr(g, attr) == pytest.approx(getattr(d, attr), rel=1e-14), attr


@settings(deadline=None, max_examples=40)
@given(st.floats(0.2, 2.0), st.floats(0.2, 2.0), st.floats(0.01, 3.0))
def test_unequal_dimer_centroid_is_nearer_the_bigger_disk(d1, d2, e):
    g = Dimer(e, d1, d2)
    x0, x1 = g.offsets[:, 0]
    assert x1 - x0 == pytest.approx(e, rel=1e-12)
    assert np.all(g.offsets[:, 1] == 0.0)
    if abs(d1 - d2) > 1e-6:
        big, small = (x0, x1) if d1 > d2 else (x1, x0)
        assert abs(big) < abs(small)
    else:
        assert abs(x0 + x1) < 1e-9


def test_each_mass_model_puts_the_origin_at_its_own_centroid():
    """The sum model weighs the lens twice, so its centre of mass differs from the exact one for
    unequal disks; each model's body frame is centred on its own centroid."""
    exact, naive = Dimer(0.6, 1.0, 0.5), Dimer(0.6, 1.0, 0.5, mass_model="sum")
    np.testing.assert_allclose(union_properties(exact.offsets, exact.radii).centroid, 0.0, atol=1e-15)
    np.testing.assert_allclose(sum_properties(naive.offsets, naive.radii).centroid, 0.0, atol=1e-15)
    assert abs(exact.offsets[0, 0] - naive.offsets[0, 0]) > 1e-3


def test_rigid_chain_layout_and_length():
    g = RigidChain(diameters=1.0, spacing=0.5, n_sites=4)      # the paper's Fig. 1a
    np.testing.assert_allclose(g.offsets, [[-0.75, 0], [-0.25, 0], [0.25, 0], [0.75, 0]], atol=1e-15)
    assert g.length == pytest.approx(2.5)
    assert g.spacing.tolist() == [0.5, 0.5, 0.5]
    h = RigidChain(diameters=[1.0, 0.5, 0.8], spacing=[0.4, 0.6])
    assert np.diff(h.offsets[:, 0]).tolist() == pytest.approx([0.4, 0.6])
    assert h.diameters.tolist() == [1.0, 0.5, 0.8]
    assert RigidChain(1.0, [0.3, 0.4]).n_sites == 3               # M follows from the gaps


def test_dimer_is_a_rigid_chain_of_two():
    g = Dimer(0.4, 1.0, 0.7)
    h = RigidChain(diameters=[1.0, 0.7], spacing=0.4)
    assert isinstance(g, RigidChain)
    np.testing.assert_allclose(g.offsets, h.offsets, atol=1e-15)
    assert g.inertia == pytest.approx(h.inertia, rel=1e-14)
    assert (g.elongation, g.diameter, g.diameter2) == (0.4, 1.0, 0.7)


def test_trimer_bond_angle():
    g = Cluster.trimer(spacing=0.5, bond_angle=np.pi)          # straight: a chain of three
    h = RigidChain(diameters=1.0, spacing=0.5, n_sites=3)
    assert g.area == pytest.approx(h.area, rel=1e-13)
    assert g.inertia == pytest.approx(h.inertia, rel=1e-13)
    t = Cluster.trimer(spacing=0.5)
    d = np.linalg.norm(t.offsets[:, None] - t.offsets[None], axis=-1)
    np.testing.assert_allclose(d[np.triu_indices(3, 1)], 0.5, rtol=1e-14)


def test_mass_given_sets_density_and_inertia():
    g = Dimer(0.5, mass=1e-3)                        # the paper: every grain has m = 1 g
    assert g.mass == 1e-3
    assert g.density == pytest.approx(1e-3 / g.area, rel=1e-14)
    assert g.inertia == pytest.approx(1e-3 * g.properties.second_moment / g.area, rel=1e-14)
    assert Dimer(0.5, density=g.density).inertia == pytest.approx(g.inertia, rel=1e-13)
    assert Dimer(0.5).density == 1.0


def test_rotated_offsets():
    g = Dimer(1.0)
    np.testing.assert_allclose(g.rotated(np.pi / 2), [[0.0, -0.5], [0.0, 0.5]], atol=1e-15)
    np.testing.assert_array_equal(g.rotated(0.0), g.offsets)
    many = g.rotated(np.linspace(0, 1, 5))
    assert many.shape == (5, 2, 2)
    np.testing.assert_allclose(many[3], g.rotated(0.75), atol=1e-15)
    with pytest.raises(GranularError, match="angle"):
        g.rotated(np.nan)


def test_grains_are_immutable():
    g = Dimer(0.5)
    for name in ("offsets", "radii", "diameters"):
        with pytest.raises(ValueError):
            getattr(g, name)[0] = 1.0
    with pytest.raises(AttributeError, match="immutable"):
        g.elongation = 2.0
    with pytest.raises(AttributeError):
        g.mass = 2.0
    with pytest.raises(ValueError):
        g.spacing[0] = 1.0
    with pytest.raises(ValueError):
        g.properties.centroid[0] = 1.0


@pytest.mark.parametrize("grain", [Dimer(0.5, mass=2.0), RigidChain(1.0, [0.3, 0.4]), Cluster.trimer()], ids=repr)
def test_pickled_and_copied_grains_stay_immutable(grain):
    for other in (pickle.loads(pickle.dumps(grain)), copy.deepcopy(grain), copy.copy(grain)):
        assert repr(other) == repr(grain) and other.inertia == grain.inertia
        np.testing.assert_array_equal(other.offsets, grain.offsets)
        check_grain(other)                            # includes the read-only arrays
        with pytest.raises(AttributeError):
            other.material = 3


def test_user_subclass_only_writes_sites():
    class Square(Grain):
        def __init__(self, side, **common):
            self.side = side
            super().__init__(**common)

        def _sites(self):
            s = self.side
            return np.array([[0, 0], [s, 0], [s, s], [0, s]], float) + 10.0, np.full(4, 0.5)

    g = Square(0.6, mass=1.0)
    np.testing.assert_allclose(g.offsets, 0.3 * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]), atol=1e-14)
    assert repr(g) == "Square(n_sites=4, mass=1.0)"
    check_grain(g)


# ====================================================================== validation
@pytest.mark.parametrize("build, name", [
    (lambda: Disk(diameter=-1.0), "diameter"),
    (lambda: Disk(diameter=np.nan), "diameter"),
    (lambda: Disk(diameter="1"), "diameter"),
    (lambda: Disk(mass=0.0), "mass"),
    (lambda: Disk(mass=np.inf), "mass"),
    (lambda: Disk(density=-2.0), "density"),
    (lambda: Disk(density=1.0, mass=1.0), "density or mass"),
    (lambda: Disk(mass_model="union"), "mass_model"),
    (lambda: Disk(material=-1), "material"),
    (lambda: Disk(material=1.5), "material"),
    (lambda: Dimer(-0.1), "elongation"),
    (lambda: Dimer(np.nan), "elongation"),
    (lambda: Dimer(0.5, diameter=0.0), "diameter"),
    (lambda: Dimer(0.5, diameter2=-1.0), "diameter2"),
    (lambda: RigidChain(diameters=1.0, spacing=0.5), "n_sites"),
    (lambda: RigidChain(diameters=1.0, spacing=0.5, n_sites=0), "n_sites"),
    (lambda: RigidChain(diameters=[1.0, 1.0], spacing=0.5, n_sites=3), "n_sites"),
    (lambda: RigidChain(diameters=[1.0, -1.0], spacing=0.5), "diameters"),
    (lambda: RigidChain(diameters=[1.0, 1.0, 1.0], spacing=[0.5]), "spacing"),
    (lambda: RigidChain(diameters=1.0, spacing=-0.5, n_sites=2), "spacing"),
    (lambda: Cluster([[0.0, 0.0], [1.0, np.nan]]), "centers"),
    (lambda: Cluster([[0.0, 0.0], [1.0, 0.0]], diameters=[1.0]), "diameters"),
    (lambda: Cluster(np.zeros((0, 2))), "centers"),
    (lambda: Cluster.trimer(bond_angle=4.0), "bond_angle"),
    (lambda: Cluster.trimer(spacing=-1.0), "spacing"),
])
def test_bad_grain_input_raises_granular_error_naming_the_parameter(build, name):
    with pytest.raises(GranularError, match=name) as info:
        build()
    assert ":" in str(info.value)                    # "Owner: parameter must be ..."


@pytest.mark.parametrize("kwargs, name", [
    (dict(n=-1), "n"),
    (dict(n=2.5), "n"),
    (dict(n=5, grain_class="E"), "grain_class"),
    (dict(n=5, grain_class=1), "grain_class"),
    (dict(n=5, diameter=-1.0), "diameter"),
    (dict(n=5, diameter=np.nan), "diameter"),
    (dict(n=5, elongation=-0.5), "elongation"),
    (dict(n=5, mass=0.0), "mass"),
    (dict(n=5, colour="red"), "colour"),
    (dict(n=5, grain_class="A", diameter2=0.5), "diameter2"),
    (dict(n=5, grain_class="B"), "diameter2"),
    (dict(n=5, grain_class="B", diameter=1.0, diameter2=1.0), "diameter2"),
    (dict(n=5, grain_class="C"), "rng"),
    (dict(n=5, grain_class="C", rng=np.random.RandomState(0)), "rng"),
    (dict(n=5, grain_class="D", rng="seed"), "rng"),
    (dict(n=5, grain_class="D", rng=1.5), "rng"),
    (dict(n=5, grain_class="D", rng=-3), "rng"),
    (dict(n=5, grain_class="C", rng=0, diameter2=0.5), "diameter2"),
    (dict(n=5, grain_class="A", diameter_distribution=lambda g, s: g.uniform(1, 2, s)), "diameter_distribution"),
    (dict(n=5, grain_class="C", rng=0, elongation_distribution=lambda g, s: g.uniform(0, 1, s)),
     "elongation_distribution"),
    (dict(n=5, grain_class="C", rng=0, diameter_distribution=3.0), "diameter_distribution"),
    (dict(n=5, grain_class="C", rng=0, diameter_distribution=lambda g, s: -np.ones(s)), "diameter_distribution"),
    (dict(n=5, grain_class="C", rng=0, diameter_distribution=lambda g, s: np.ones(3)), "diameter_distribution"),
    (dict(n=5, grain_class="D", rng=0, elongation_distribution=lambda g, s: np.full(s, np.nan)),
     "elongation_distribution"),
])
def test_bad_population_input_raises_granular_error_naming_the_parameter(kwargs, name):
    with pytest.raises(GranularError, match=name):
        dimer_population(**kwargs)


# ====================================================================== populations
def test_grain_classes_are_the_papers_four():
    assert sorted(GRAIN_CLASSES) == ["A", "B", "C", "D"]


@pytest.mark.parametrize("cls, kw", [
    ("A", dict(elongation=0.5)),
    ("B", dict(diameter2=0.6, elongation=0.5)),
    ("C", dict(elongation=0.5, rng=1)),
    ("D", dict(elongation=0.5, rng=1)),
])
@pytest.mark.parametrize("n", [0, 1, 37])
def test_population_counts(cls, kw, n):
    grains = dimer_population(n, cls, **kw)
    assert len(grains) == n and all(isinstance(g, Dimer) for g in grains)


def test_class_a_is_one_shared_grain():
    """Class A: every grain is the same object, so 10 000 grains cost one (what made it fast; a test of
    the sharing, not of a time)."""
    grains = dimer_population(10_000, "A", elongation=0.5, mass=1e-3)
    assert len(grains) == 10_000 and len({id(g) for g in grains}) == 1
    g = grains[0]
    assert (g.diameter, g.diameter2, g.elongation, g.mass) == (1.0, 1.0, 0.5, 1e-3)
    assert dimer_population(3, "a", diameter2=1.0)[0].diameter2 == 1.0     # case-insensitive; equal d2 ok


def test_class_b_constant_unequal_diameters():
    grains = dimer_population(20, "B", diameter=1.0, diameter2=0.5, elongation=0.3)
    assert len({id(g) for g in grains}) == 1
    assert grains[0].diameters.tolist() == [1.0, 0.5] and grains[0].elongation == 0.3


def test_class_c_random_diameters_constant_elongation():
    grains = dimer_population(1000, "C", diameter=2.0, elongation=0.4, rng=np.random.default_rng(3))
    d = np.array([g.diameters for g in grains])
    assert d.min() >= 1.6 and d.max() <= 2.4                      # uniform on [0.8, 1.2] * diameter
    assert abs(d.mean() - 2.0) < 0.02 and abs(np.corrcoef(d.T)[0, 1]) < 0.1   # independent draws
    assert {g.elongation for g in grains} == {0.4}


def test_class_d_random_diameters_and_elongation():
    grains = dimer_population(1000, "D", elongation=0.5, rng=7)
    e = np.array([g.elongation for g in grains])
    assert e.min() >= 0.0 and e.max() <= 1.0 and abs(e.mean() - 0.5) < 0.02
    e0 = np.array([g.elongation for g in dimer_population(1000, "D", diameter=2.0, rng=7)])
    assert e0.max() <= 2.0 and e0.max() > 1.9                     # e = 0: uniform on [0, diameter]


def test_custom_distributions_are_used():
    grains = dimer_population(
        50, "D", rng=0,
        diameter_distribution=lambda g, size: g.choice([0.5, 1.0], size=size),
        elongation_distribution=lambda g, size: np.full(size, 0.25))
    assert {float(x) for g in grains for x in g.diameters} <= {0.5, 1.0}
    assert {g.elongation for g in grains} == {0.25}
    assert len({id(g) for g in grains}) <= 4                      # only four distinct shapes: cached


@pytest.mark.parametrize("cls", ["C", "D"])
def test_populations_are_reproducible_and_leave_global_state_alone(cls):
    np.random.seed(123)
    before = np.random.get_state()[1].copy()

    def params(grains):
        return [(g.diameter, g.diameter2, g.elongation) for g in grains]

    a = params(dimer_population(100, cls, elongation=0.5, rng=11))
    b = params(dimer_population(100, cls, elongation=0.5, rng=np.random.default_rng(11)))
    c = params(dimer_population(100, cls, elongation=0.5, rng=12))
    assert a == b and a != c
    np.testing.assert_array_equal(np.random.get_state()[1], before)


def test_population_forwards_grain_keywords():
    grains = dimer_population(30, "D", elongation=0.5, rng=2, mass=1e-3, material=1, mass_model="sum")
    assert {g.mass for g in grains} == {1e-3}
    assert {g.material for g in grains} == {1}
    assert {g.mass_model for g in grains} == {"sum"}


# ====================================================================== check_grain catches broken grains
def _ro(a):
    a = np.array(a)
    a.setflags(write=False)
    return a


class NotCentred(Dimer):
    @property
    def offsets(self):
        return _ro(super().offsets + [0.1, 0.0])


class Writeable(Dimer):
    @property
    def offsets(self):
        return np.array(super().offsets)


class SmallBoundingRadius(Dimer):
    @property
    def bounding_radius(self):
        return 0.5


class Clockwise(Dimer):
    def rotated(self, angle):
        return super().rotated(-angle)


class WrongInertia(Dimer):
    @property
    def inertia(self):
        return 2 * super().inertia


class WrongArea(Dimer):
    @property
    def area(self):
        return 1.1 * super().area


class NegativeMass(Dimer):
    @property
    def mass(self):
        return -1.0


class Float32Radii(Dimer):
    @property
    def radii(self):
        return _ro(super().radii.astype(np.float32))


class WrongShape(Dimer):
    @property
    def offsets(self):
        return _ro(super().offsets.ravel())


@pytest.mark.parametrize("broken, check", [
    (NotCentred, "centroid"),
    (Writeable, "read-only"),
    (SmallBoundingRadius, "bounding_radius"),
    (Clockwise, "rotation"),
    (WrongInertia, "inertia"),
    (WrongArea, "area"),
    (NegativeMass, "positive"),
    (Float32Radii, "arrays"),
    (WrongShape, "arrays"),
])
def test_check_grain_catches_broken_grains(broken, check):
    with pytest.raises(AssertionError, match=rf"check_grain\[{check}\]") as info:
        check_grain(broken(0.8, 1.0, 0.7))
    assert broken.__name__ in str(info.value)


def test_check_grain_rejects_non_grains():
    with pytest.raises(AssertionError, match=r"check_grain\[interface\]"):
        check_grain(object())

"""Tests of granular.analysis: surface profiles, angles of repose, packing, coordination.

Synthetic piles of known angle
------------------------------
A triangular lattice of touching disks of diameter ``d = 1`` is cut by the
line ``h = H - x tan(alpha)``: a disk is kept when it lies entirely below the
line (centre at least ``r`` from it). The top of the kept disks is a scalloped
staircase within about one diameter below the line.

Tolerance of the least-squares angle: the fit uses the bins between 10% and
90% of the height, a window of horizontal length ``l = 0.8 H / tan(alpha)``.
Roughness of one grain diameter can tilt the fitted line by at most about one
diameter over that window, ``tol = atan(d / l)``: 0.87 deg (20 deg), 1.38 deg
(30 deg), 2.0 deg (40 deg) for ``H = 30 d``. Measured errors are ten times
smaller (<= 0.2 deg).
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace as NS

import numpy as np
import pytest

from granular.analysis import (AngleFit, SurfaceProfile, contact_pairs, coordination_number, creep_rate, fill_height,
                               fit_angle, geometric_angle, packing_fraction, partner_counts, pile_angles,
                               porosity, surface_profile)
from granular.analysis import profile as profile_mod
from granular.contacts import Contacts
from granular.errors import GranularError

R = 0.5          # disk radius of the synthetic piles
D = 2 * R
HEX = math.pi / (2 * math.sqrt(3))   # 0.9069, packing fraction of touching disks on a triangular lattice


# ---------------------------------------------------------------------------- builders
def hex_lattice(width, height, r=R, x0=0.0):
    """Touching disks of radius r on a triangular lattice filling [x0, x0+width] x [0, height]."""
    d = 2 * r
    ni = int(width / d) + 2
    nj = int(height / (d * math.sqrt(3) / 2)) + 2
    i, j = np.meshgrid(np.arange(ni), np.arange(nj))
    x = x0 + r + i * d + (j % 2) * r
    y = r + j * d * math.sqrt(3) / 2
    return x.ravel(), y.ravel()


def ramp(alpha, H=30.0, plateau=None):
    """Disks below h = H - x tan(alpha), leaning on a wall at x = 0 (optionally capped at `plateau`)."""
    t = math.tan(math.radians(alpha))
    L = H / t
    x, y = hex_lattice(L + 2, H + 2)
    keep = (H - x * t - y) * math.cos(math.radians(alpha)) >= R
    if plateau is not None:
        keep &= y + R <= plateau
    return x[keep], y[keep], L


def tolerance(alpha, H=30.0, lower=0.1, upper=0.9):
    """atan(d / l): one diameter of roughness over the fit window (see the module docstring)."""
    window = (upper - lower) * H / math.tan(math.radians(alpha))
    return math.degrees(math.atan(D / window))


# ---------------------------------------------------------------------------- surface_profile
def test_single_disk_is_a_semicircle():
    x0, y0, r, floor = 3.3, 2.0, 1.2, 0.5
    p = surface_profile([x0], [y0], r, x_min=0.0, x_max=8.0, bins=50, floor=floor)
    c = p.centers
    inside = np.abs(c - x0) < r
    expect = np.where(inside, y0 + np.sqrt(np.clip(r * r - (c - x0) ** 2, 0, None)) - floor, 0.0)
    np.testing.assert_allclose(p.height, expect, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(p.occupied, inside)
    np.testing.assert_allclose(p.edges, np.linspace(0.0, 8.0, 51))
    assert p.centers.shape == p.height.shape == p.occupied.shape == (50,)


def test_profile_matches_brute_force_with_chunks(monkeypatch):
    rng = np.random.default_rng(3)
    n = 400
    x = rng.uniform(-2.0, 22.0, n)
    y = rng.uniform(0.0, 10.0, n)
    r = rng.uniform(0.2, 1.5, n)
    monkeypatch.setattr(profile_mod, "_PAIR_BUDGET", 97)        # force many chunks
    p = surface_profile(x, y, r, x_min=0.0, x_max=20.0, bins=137, floor=-1.0)
    dx = p.centers[None, :] - x[:, None]
    cov = np.abs(dx) < r[:, None]
    top = np.where(cov, y[:, None] + np.sqrt(np.clip(r[:, None] ** 2 - dx ** 2, 0, None)), -np.inf).max(0)
    np.testing.assert_array_equal(p.occupied, cov.any(0))
    np.testing.assert_allclose(p.height, np.where(cov.any(0), top + 1.0, 0.0), atol=1e-12)


def test_profile_arrays_are_read_only():
    p = surface_profile([1.0], [1.0], 1.0, x_min=0.0, x_max=2.0, bins=4)
    with pytest.raises(ValueError):
        p.height[0] = 5.0


# ---------------------------------------------------------------------------- angles of repose
@pytest.mark.parametrize("alpha", [20.0, 30.0, 40.0])
def test_fit_angle_of_lattice_ramp(alpha):
    x, y, L = ramp(alpha)
    p = surface_profile(x, y, R, x_min=0.0, x_max=1.1 * L, bins=100)
    fit = fit_angle(p)
    assert isinstance(fit, AngleFit)
    assert abs(fit.angle - alpha) < tolerance(alpha)
    assert abs(fit.angle - alpha) < 0.25                       # measured: <= 0.05 deg at H = 30 d
    assert fit.slope < 0 and fit.n_points > 50 and fit.r_squared > 0.99
    assert 0 < fit.stderr < 0.5
    # the region holds the bins between 10% and 90% of the maximum height
    h = p.height[(p.centers >= fit.region[0]) & (p.centers <= fit.region[1])]
    assert h.min() >= 0.1 * p.max_height and h.max() <= 0.9 * p.max_height
    # eq. (2) agrees with the least-squares angle on a clean triangle
    assert abs(geometric_angle(p) - fit.angle) < 2.0


@pytest.mark.parametrize("alpha", [20.0, 30.0, 40.0])
def test_fit_angle_of_rough_polydisperse_ramp(alpha):
    t = math.tan(math.radians(alpha))
    H = 30.0
    for seed in range(3):
        rng = np.random.default_rng(seed)
        x, y = hex_lattice(H / t + 2, H + 2)
        x = x + rng.uniform(-0.1, 0.1, x.size)
        y = y + rng.uniform(-0.1, 0.1, x.size)
        r = rng.uniform(0.4, 0.5, x.size)
        keep = ((H - x * t - y) * math.cos(math.radians(alpha)) >= r) & (y >= r)
        p = surface_profile(x[keep], y[keep], r[keep], x_min=0.0, x_max=1.1 * H / t)
        assert abs(fit_angle(p).angle - alpha) < tolerance(alpha)   # measured: <= 0.35 deg
        assert abs(geometric_angle(p) - alpha) < 2.5                 # measured: <= 1.9 deg


@pytest.mark.parametrize("alpha", [20.0, 30.0, 40.0])
def test_default_region_drops_the_plateau(alpha):
    x, y, L = ramp(alpha, H=30.0, plateau=22.0)
    p = surface_profile(x, y, R, x_min=0.0, x_max=1.1 * L, bins=100)
    fit = fit_angle(p)
    assert abs(fit.angle - alpha) < tolerance(alpha)
    # a fit through every occupied bin is pulled towards 0 by the plateau and the toe
    naive = fit_angle(p, region=(p.x_min, p.x_max))
    assert naive.angle < alpha - 3.0
    assert naive.n_points == int(p.occupied.sum())


def test_region_override():
    x, y, L = ramp(30.0)
    p = surface_profile(x, y, R, x_min=0.0, x_max=1.1 * L, bins=100)
    fit = fit_angle(p, region=(10.0, 30.0))
    assert 10.0 <= fit.region[0] < fit.region[1] <= 30.0
    assert abs(fit.angle - 30.0) < math.degrees(math.atan(D / 20.0))   # one diameter over the window


def test_detached_grain_beyond_the_toe_is_ignored():
    x, y, L = ramp(30.0, H=10.0)
    p0 = surface_profile(x, y, R, x_min=0.0, x_max=30.0, bins=100)
    p1 = surface_profile(np.append(x, 27.0), np.append(y, R), R, x_min=0.0, x_max=30.0, bins=100)
    assert fit_angle(p1).angle == pytest.approx(fit_angle(p0).angle, abs=1e-12)
    assert geometric_angle(p1) == pytest.approx(geometric_angle(p0), abs=1e-12)


@pytest.mark.parametrize("alpha", [20.0, 40.0])
def test_mirror_side_left_gives_the_same_angle(alpha):
    x, y, L = ramp(alpha)
    X = 1.1 * L
    p = surface_profile(x, y, R, x_min=0.0, x_max=X, bins=100)
    q = surface_profile(X - x, y, R, x_min=0.0, x_max=X, bins=100)
    np.testing.assert_allclose(q.height, p.height[::-1], atol=1e-9)
    right, left = fit_angle(p), fit_angle(q, side="left")
    assert left.slope > 0 and left.side == "left"
    assert left.angle == pytest.approx(right.angle, abs=1e-6)
    assert left.stderr == pytest.approx(right.stderr, rel=1e-6)
    assert geometric_angle(q, side="left") == pytest.approx(geometric_angle(p), abs=1e-6)


def test_wrong_side_gives_a_negative_angle_or_an_error():
    x, y, L = ramp(30.0)
    q = surface_profile(1.1 * L - x, y, R, x_min=0.0, x_max=1.1 * L, bins=100)
    with pytest.raises(GranularError, match="fit_angle: the slope region"):
        fit_angle(q, side="right")          # the summit is at the right end: nothing downhill
    assert fit_angle(q, side="right", region=(5.0, 40.0)).angle < 0


@pytest.mark.parametrize("alpha", [25.0, 35.0])
def test_pile_angles_of_symmetric_heap(alpha):
    t = math.tan(math.radians(alpha))
    H = 25.0
    c = R + D * math.ceil(H / t + 3)            # a lattice column: the lattice is mirror symmetric about c
    x, y = hex_lattice(2 * c + 2, H + 2)
    keep = (H - np.abs(x - c) * t - y) * math.cos(math.radians(alpha)) >= R
    x, y = x[keep], y[keep]
    p = surface_profile(x, y, R, x_min=c - H / t - 5, x_max=c + H / t + 5, bins=100)
    a = pile_angles(p)
    assert set(a) == {"left", "right"}
    assert a["left"].side == "left" and a["right"].side == "right"
    assert a["left"].angle == pytest.approx(a["right"].angle, abs=1e-6)
    assert a["left"].n_points == a["right"].n_points
    assert abs(a["left"].angle - alpha) < tolerance(alpha, H=H)
    assert a["left"].region[1] < c < a["right"].region[0]


def test_pile_angles_asymmetric_heap():
    xc = np.arange(0.25, 60.0, 0.5)
    h = np.clip(np.minimum(20 + (xc - 30) * math.tan(math.radians(40)),
                           20 - (xc - 30) * math.tan(math.radians(25))), 0, None)
    a = pile_angles(SurfaceProfile.from_heights(h, x_min=0.0, x_max=60.0))
    assert a["left"].angle == pytest.approx(40.0, abs=1e-9)
    assert a["right"].angle == pytest.approx(25.0, abs=1e-9)


def test_fit_statistics_of_an_exact_line():
    xc = np.arange(0.5, 50.0)
    p = SurfaceProfile.from_heights(30.0 - 0.5 * xc, x_min=0.0, x_max=50.0)
    fit = fit_angle(p)
    assert fit.slope == pytest.approx(-0.5) and fit.intercept == pytest.approx(30.0)
    assert fit.angle == pytest.approx(math.degrees(math.atan(0.5)))
    assert fit.stderr == pytest.approx(0.0, abs=1e-9) and fit.r_squared == pytest.approx(1.0)
    np.testing.assert_allclose(fit.line([0.0, 10.0]), [30.0, 25.0])


def test_stderr_matches_scipy_linregress():
    from scipy.stats import linregress
    rng = np.random.default_rng(0)
    xc = np.arange(0.5, 50.0)
    h = 40.0 - 0.7 * xc + rng.normal(0, 0.5, xc.size)
    p = SurfaceProfile.from_heights(np.clip(h, 0.0, None), x_min=0.0, x_max=50.0)
    fit = fit_angle(p, region=(5.0, 45.0))
    m = (p.centers >= 5.0) & (p.centers <= 45.0)
    ref = linregress(p.centers[m], p.height[m])
    assert fit.slope == pytest.approx(ref.slope)
    assert fit.r_squared == pytest.approx(ref.rvalue ** 2)
    assert fit.stderr == pytest.approx(math.degrees(ref.stderr / (1 + ref.slope ** 2)))


# ---------------------------------------------------------------------------- packing
def test_packing_fraction_of_one_disk():
    rng = np.random.default_rng(7)
    r, A = 1.0, 16.0
    spacing = r / 10
    bound = 2 * math.sqrt(2) * spacing * (2 * math.pi * r) / A       # documented worst case
    for cx, cy in rng.uniform(-0.5, 0.5, (8, 2)):
        phi = packing_fraction([cx], [cy], r, region=(-2.0, 2.0, -2.0, 2.0))
        exact = math.pi * r * r / A
        assert abs(phi - exact) <= bound
        assert abs(phi - exact) / exact < 0.02                        # measured: <= 1.6%
    fine = packing_fraction([0.1], [0.2], r, region=(-2.0, 2.0, -2.0, 2.0), resolution=r / 50)
    assert abs(fine - math.pi / A) / (math.pi / A) < 2e-3


def test_packing_fraction_of_hexagonal_packing():
    x, y = hex_lattice(30.0, 30.0)
    # interior region of whole unit cells (width 1 x height sqrt(3))
    cells = (4.0, 24.0, 3 * math.sqrt(3) / 2 * 2, 3 * math.sqrt(3) + 8 * math.sqrt(3))
    assert packing_fraction(x, y, R, region=cells) == pytest.approx(HEX, abs=5e-3)     # measured 0.9103
    assert packing_fraction(x, y, R, region=cells, resolution=R / 20) == pytest.approx(HEX, abs=1.5e-3)
    # an arbitrary interior window
    assert packing_fraction(x, y, R, region=(5.3, 21.7, 6.1, 19.4)) == pytest.approx(HEX, abs=6e-3)
    assert porosity(x, y, R, region=cells) == pytest.approx(
        1 - packing_fraction(x, y, R, region=cells))


def test_packing_fraction_polydisperse_is_exact_on_its_grid():
    rng = np.random.default_rng(11)
    n = 60
    x, y = rng.uniform(-0.5, 5.5, n), rng.uniform(-0.5, 4.5, n)
    r = rng.uniform(0.1, 0.8, n)                 # size ratio 8: many centres within max radius
    h = 0.05
    phi = packing_fraction(x, y, r, region=(0.0, 5.0, 0.0, 4.0), resolution=h)
    gx, gy = np.meshgrid((np.arange(100) + 0.5) * h, (np.arange(80) + 0.5) * h)
    d2 = (gx.ravel()[:, None] - x) ** 2 + (gy.ravel()[:, None] - y) ** 2
    brute = np.any(d2 < r * r, axis=1).mean()
    assert phi == pytest.approx(brute, abs=1.0 / 8000)


def test_packing_fraction_counts_overlaps_once_and_clips_to_region():
    one = packing_fraction([0.0], [0.0], 1.0, region=(-2.0, 2.0, -2.0, 2.0))
    two = packing_fraction([0.0, 0.0], [0.0, 0.0], 1.0, region=(-2.0, 2.0, -2.0, 2.0))
    assert one == two
    assert packing_fraction([0.0], [0.0], 1.0, region=(-1.0, 1.0, -1.0, 1.0)) < 1.0
    assert packing_fraction([0.0], [0.0], 5.0, region=(-1.0, 1.0, -1.0, 1.0)) == 1.0
    assert packing_fraction([10.0], [10.0], 1.0, region=(-1.0, 1.0, -1.0, 1.0)) == 0.0


def test_fill_height_of_a_flat_box():
    x, y = hex_lattice(20.0, 10.0)
    keep = (y <= 10.0) & (x <= 20.0 - R)
    p = surface_profile(x[keep], y[keep], R, x_min=0.0, x_max=20.0, bins=100)
    top = y[keep].max() + R
    assert top - 0.15 < fill_height(p) <= top
    assert fill_height(SurfaceProfile.from_heights([2.0, 4.0, 0.0], x_min=0, x_max=3)) == 3.0


# ---------------------------------------------------------------------------- contacts
def _hand_made_sets():
    # bodies 0-1 touch at two sites (dimers), 1-2, 2-3 (listed reversed), 4 is a rattler
    site = NS(kind="site", contacts=NS(body_i=np.array([0, 0, 1, 3]), body_j=np.array([1, 1, 2, 2])))
    floor = NS(kind="floor", contacts=NS(body_i=np.array([0, 0, 3]), body_j=np.array([-1, -1, -1])))
    left = NS(kind="left", contacts=NS(body_i=np.array([0]), body_j=np.array([-1])))
    return [site, floor, left]


def test_contact_pairs_unique():
    sets = _hand_made_sets()
    p = contact_pairs(sets)
    assert p.shape == (2, 3) and p.dtype == np.int64
    assert p.T.tolist() == [[0, 1], [1, 2], [2, 3]]
    assert contact_pairs(sets[1:]).shape == (2, 0)


def test_coordination_number_of_hand_made_contacts():
    sets = _hand_made_sets()
    assert partner_counts(sets, 5).tolist() == [1, 2, 2, 1, 0]
    assert coordination_number(sets, 5) == pytest.approx(6 / 5)
    assert partner_counts(sets, 5, include_walls=True).tolist() == [3, 2, 2, 2, 0]
    assert coordination_number(sets, 5, include_walls=True) == pytest.approx(9 / 5)
    assert coordination_number(sets, 5, fixed=[4]) == pytest.approx(6 / 4)
    mask = np.array([False, False, False, True, True])
    assert coordination_number(sets, 5, fixed=mask) == pytest.approx(5 / 3)


def test_coordination_number_from_contacts_batches():
    # Contacts.from_arrays numbers the bodies 0..n-1 per entry; set the owners explicitly
    c = Contacts.from_arrays(xi=[0.0, 0.0, 1.0], yi=[0.0, 0.5, 0.0], ri=[0.5] * 3,
                             xj=[0.95, 0.95, 1.95], yj=[0.0, 0.5, 0.0], rj=[0.5] * 3)
    c = replace(c, body_i=np.array([0, 0, 1]), body_j=np.array([1, 1, 2]))
    sets = [NS(kind="site", contacts=c, forces=None)]
    assert coordination_number(sets, 3) == pytest.approx(4 / 3)


def test_coordination_number_from_a_simulation():
    from granular import Dimer, Disk, FlatWall, LinearSpringDashpot, Simulation
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=1.0, friction=0.5), gravity=(0.0, 0.0),
                     walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")])
    sim.add_grains(Disk(diameter=1.0, mass=1.0),
                   positions=[[0.0, 0.49], [0.99, 0.49], [1.98, 0.49], [-3.0, 3.0]])
    sim.add_grains(Dimer(elongation=0.5, mass=1.0), positions=[[3.0, 3.0], [3.99, 3.0]],
                   angles=[np.pi / 2] * 2)                   # two upright dimers touching at two sites
    sets = sim.contacts()
    assert contact_pairs(sets).T.tolist() == [[0, 1], [1, 2], [4, 5]]
    assert partner_counts(sets, sim.state.n_bodies, include_walls=True).tolist() == [2, 3, 2, 0, 1, 1]
    assert coordination_number(sets, sim.state.n_bodies) == pytest.approx(6 / 6)


# ---------------------------------------------------------------------------- bad inputs
def _profile():
    return SurfaceProfile.from_heights(np.clip(20.0 - np.arange(0.5, 40.0), 0, None), x_min=0.0, x_max=40.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(bins=0), "surface_profile: bins must be an integer >= 1"),
    (dict(bins=2.5), "surface_profile: bins"),
    (dict(bins=True), "surface_profile: bins"),
    (dict(x_min=5.0, x_max=5.0), "surface_profile: x_max must be > x_min"),
    (dict(x_min=5.0, x_max=1.0), "surface_profile: x_max must be > x_min"),
    (dict(x_max=float("nan")), "surface_profile: x_max must be finite"),
    (dict(floor=float("inf")), "surface_profile: floor"),
    (dict(y=[1.0, float("nan")]), "surface_profile: y must be finite .* index 1"),
    (dict(x=[], y=[]), "surface_profile: x must hold at least one site"),
    (dict(y=[1.0]), "surface_profile: y must have the shape of x"),
    (dict(radius=[0.5, -0.5]), "surface_profile: radius must be > 0"),
    (dict(x=[[1.0, 2.0]], y=[[1.0, 2.0]]), "surface_profile: x must be a 1-D array"),
])
def test_surface_profile_rejects_bad_input(kwargs, match):
    args = dict(x=[1.0, 2.0], y=[1.0, 1.0], radius=0.5, x_min=0.0, x_max=4.0)
    args.update(kwargs)
    with pytest.raises(GranularError, match=match):
        surface_profile(args.pop("x"), args.pop("y"), args.pop("radius"), **args)


def test_profile_rejects_nan_heights_and_bad_shapes():
    with pytest.raises(GranularError, match="SurfaceProfile: height must be finite"):
        SurfaceProfile.from_heights([1.0, float("nan"), 2.0], x_min=0.0, x_max=3.0)
    with pytest.raises(GranularError, match="SurfaceProfile: edges must have 4 entries"):
        SurfaceProfile([0.5, 1.5, 2.5], [1.0, 1.0, 1.0], [0.0, 1.0, 2.0], [True] * 3)
    with pytest.raises(GranularError, match="SurfaceProfile: edges must increase"):
        SurfaceProfile([0.5, 1.5], [1.0, 1.0], [2.0, 1.0, 0.0], [True, True])
    with pytest.raises(GranularError, match="from_heights: height must hold at least one bin"):
        SurfaceProfile.from_heights([], x_min=0.0, x_max=1.0)


def test_fit_angle_rejects_bad_input():
    p = _profile()
    with pytest.raises(GranularError, match="fit_angle: the slope region must hold at least 3 .* got 1"):
        fit_angle(p, region=(0.0, 1.0))
    with pytest.raises(GranularError, match="fit_angle: region must be"):
        fit_angle(p, region=(3.0, 1.0))
    with pytest.raises(GranularError, match="fit_angle: region must be a pair"):
        fit_angle(p, region=5.0)
    with pytest.raises(GranularError, match="fit_angle: lower and upper"):
        fit_angle(p, lower=0.9, upper=0.1)
    with pytest.raises(GranularError, match="fit_angle: upper must be finite"):
        fit_angle(p, upper=float("nan"))
    with pytest.raises(GranularError, match="fit_angle: unknown side"):
        fit_angle(p, side="up")
    with pytest.raises(GranularError, match="fit_angle: profile must be a SurfaceProfile"):
        fit_angle(np.zeros(10))
    empty = SurfaceProfile.from_heights(np.zeros(10), x_min=0.0, x_max=10.0)
    with pytest.raises(GranularError, match="fit_angle: profile must have at least one occupied bin"):
        fit_angle(empty)
    with pytest.raises(GranularError, match="fill_height: profile must have at least one occupied bin"):
        fill_height(empty)
    with pytest.raises(GranularError, match="pile_angles: the slope region must hold at least 3"):
        pile_angles(p)                                   # no left flank: the summit is at the wall


def test_geometric_angle_needs_the_pile_at_the_wall():
    h = np.zeros(20)
    h[5:15] = 3.0
    p = SurfaceProfile.from_heights(h, x_min=0.0, x_max=20.0)
    with pytest.raises(GranularError, match="geometric_angle: the bin next to the wall .* must be occupied"):
        geometric_angle(p)
    with pytest.raises(GranularError, match="geometric_angle: the bin next to the wall"):
        geometric_angle(p, side="left")


def test_packing_rejects_bad_input():
    with pytest.raises(GranularError, match="packing_fraction: region must be a rectangle"):
        packing_fraction([0.0], [0.0], 1.0, region=(0.0, 1.0))
    with pytest.raises(GranularError, match="packing_fraction: region must be .* x1 > x0"):
        packing_fraction([0.0], [0.0], 1.0, region=(1.0, 0.0, 0.0, 1.0))
    with pytest.raises(GranularError, match="packing_fraction: resolution must be > 0"):
        packing_fraction([0.0], [0.0], 1.0, region=(0.0, 1.0, 0.0, 1.0), resolution=-0.1)
    with pytest.raises(GranularError, match="packing_fraction: resolution must give at most"):
        packing_fraction([0.0], [0.0], 1.0, region=(0.0, 1.0, 0.0, 1.0), resolution=1e-6)
    with pytest.raises(GranularError, match="packing_fraction: x must hold at least one site"):
        packing_fraction([], [], 1.0, region=(0.0, 1.0, 0.0, 1.0))
    with pytest.raises(GranularError, match="porosity: radius must be > 0"):
        porosity([0.0], [0.0], 0.0, region=(0.0, 1.0, 0.0, 1.0))


def test_contact_functions_reject_bad_input():
    sets = _hand_made_sets()
    with pytest.raises(GranularError, match="coordination_number: n_bodies must be an integer >= 1"):
        coordination_number(sets, 0)
    with pytest.raises(GranularError, match="partner_counts: body indices .* n_bodies=3"):
        coordination_number(sets, 3)
    with pytest.raises(GranularError, match="coordination_number: fixed must leave at least one body"):
        coordination_number(sets, 5, fixed=np.ones(5, bool))
    with pytest.raises(GranularError, match="coordination_number: fixed must be a bool mask of length"):
        coordination_number(sets, 5, fixed=[True, False])
    with pytest.raises(GranularError, match="coordination_number: fixed must hold body indices"):
        coordination_number(sets, 5, fixed=[7])
    with pytest.raises(GranularError, match=r"contact_pairs: contact_sets\[0\] must have a kind"):
        contact_pairs([np.zeros(3)])
    with pytest.raises(GranularError, match="contact_pairs: contact_sets must be a list"):
        contact_pairs(5)


# ------------------------------------------------------------------------------------------ creep
def test_creep_rate_recovers_a_linear_drift_and_its_error():
    # alpha(t) = 12 - 0.03 t plus alternating +-0.01 deg: the LSQ slope of the tail is the drift up to the
    # noise's own slope; its standard error is sqrt(sum r^2/(n-2) / sum (t - tbar)^2)
    t = np.arange(0.0, 40.0, 2.0)
    noise = 0.01 * (-1.0) ** np.arange(t.size)
    c = creep_rate(t, 12.0 - 0.03 * t + noise, window=10.0)
    tail = t >= t.max() - 10.0                                  # 28, 30, ..., 38
    tc = t[tail] - t[tail].mean()
    slope_noise = tc @ noise[tail] / (tc @ tc)
    assert c["rate"] == pytest.approx(-0.03 + slope_noise, rel=1e-12)
    assert c["window"] == 10.0 and c["change"] == pytest.approx(10.0 * c["rate"], rel=1e-12)
    assert c["stderr"] > 0 and c["creeping"] is True


def test_creep_rate_calls_noise_and_tiny_drifts_not_creeping():
    t = np.arange(0.0, 20.0, 2.0)
    jitter = 0.3 * (-1.0) ** np.arange(t.size)                  # big scatter, no trend beyond its own
    assert creep_rate(t, 10.0 + jitter)["creeping"] is False
    assert creep_rate(t, 10.0 + 0.005 * t)["creeping"] is False   # 0.05 deg over the window: below 0.1 deg
    assert creep_rate(t, 10.0 + 0.005 * t, tolerance=0.01)["creeping"] is True


def test_creep_rate_with_too_short_a_history_says_it_cannot_tell():
    c = creep_rate([1.0, 2.0], [10.0, 10.5])
    assert c["rate"] is None and c["creeping"] is None
    assert creep_rate([1.0, 2.0, np.nan], [10.0, np.nan, 3.0])["rate"] is None


@pytest.mark.parametrize("kw, match", [({"window": 0.0}, "window must be a positive time"),
                                       ({"t": [1.0, 2.0]}, "t and angle must have the same length")])
def test_creep_rate_rejects_bad_input(kw, match):
    args = {"t": [1.0, 2.0, 3.0], "angle": [1.0, 2.0, 3.0], **kw}
    with pytest.raises(GranularError, match=match):
        creep_rate(args.pop("t"), args.pop("angle"), **args)

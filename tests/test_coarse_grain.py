"""Coarse-grained fields (granular.analysis.coarse_grain) against their conservation laws and closed forms.

* integrated over a grid that holds every kernel, the contact stress is the Love-Weber sum (not divided
  by an area), the density the total mass, the momentum density the total momentum;
* in a static pile the coarse-grained stress carries the weight: the integral of sigma_yy across the
  box at height y0 is g times the (coarse-grained) mass above y0 (momentum balance, derived below);
* the line integral of a Gaussian along a branch has a closed form with erf;
* a uniform translation has no kinetic stress (Galilean invariance).

The periodic-box version of the first test ("the CG stress integrated over a periodic box equals the
virial stress", issue 24) waits for periodic boundaries (issue 24, section 1).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import simpson, trapezoid
from scipy.special import erf

from granular import Disk, LinearSpringDashpot, Simulation
from granular.analysis.coarse_grain import GaussianKernel, LucyKernel, coarse_grain, deposit, get_kernel
from granular.analysis.stress import body_moments, contact_records, stress
from granular.engine.base import numba_available
from granular.errors import GranularError

from measure_scenes import GRAVITY, settled_scene


def engines():
    out = ["numpy", "reference"]
    if numba_available()[0]:
        out.insert(1, "compiled")
    return out


def sampling_error(kernel, h: float, trials: int = 64) -> float:
    r"""max |h^2 sum_grid phi(r_g - P) - 1| over random positions P of a source on a grid of spacing h.

    Every coarse-grained integral is a sum of such sampled kernels with weights, so
    |integral - exact| <= this * sum |weights|: the tolerance of the integral tests, from the kernel alone.
    """
    g = np.arange(-kernel.cutoff - 2 * h, kernel.cutoff + 2 * h, h)
    P = np.random.default_rng(0).uniform(-h, h, (2, trials))
    f = deposit(P, np.eye(trials), g, g, kernel)
    return float(np.max(np.abs(f.sum(axis=(1, 2)) * h * h - 1.0)))


def grid(sim, h, margin):
    """A grid of spacing h over every body, wall contact and kernel (``margin``: the cut-off plus a grain)."""
    q = sim.state.q[:2]
    x = np.arange(q[0].min() - margin, q[0].max() + margin + h, h)
    y = np.arange(q[1].min() - margin, q[1].max() + margin + h, h)
    return x, y


@pytest.mark.parametrize("kernel", ["lucy", "gaussian"])
@pytest.mark.parametrize("engine", engines())
def test_integrals_are_the_love_weber_sum_the_mass_and_the_momentum(kernel, engine):
    sim = settled_scene("frictional", engine)
    rng = np.random.default_rng(1)
    sim.state.v[:2] = rng.normal(0.0, 0.3, sim.state.v[:2].shape)          # momentum to integrate
    w, h = 0.5, 0.1
    k = get_kernel(kernel, w)
    x, y = grid(sim, h, k.cutoff + 1.0)
    cg = coarse_grain(sim, x, y, w, kernel=kernel)
    eps = sampling_error(k, h)
    assert eps < 1e-2
    rec = contact_records(sim)
    M = body_moments(rec, sim.state.n_bodies).sum(axis=0)                 # sum_b M^b = A sigma^c
    np.testing.assert_allclose(M, stress(sim, area=1.0, kinetic="none").contact, rtol=1e-12)
    bound = eps * np.abs(rec.moment).sum(axis=0) + 1e-12
    assert np.all(np.abs(cg.integrate(cg.contact_stress) - M) <= bound), (cg.integrate(cg.contact_stress), M, bound)
    st = sim.state
    assert abs(cg.integrate(cg.density) - st.mass.sum()) <= eps * st.mass.sum()
    p = st.v[:2] @ st.mass
    assert np.all(np.abs(cg.integrate(cg.momentum) - p) <= eps * np.abs(st.v[:2]) @ st.mass)
    # the kinetic stress integrates to sum m v v minus the part of the local mean flow, and is
    # positive semi-definite (a sum of m v' v'^T weighted by phi >= 0)
    kin = np.moveaxis(cg.kinetic_stress, (0, 1), (-2, -1))
    assert np.all(np.linalg.eigvalsh(kin) > -1e-12 * np.abs(kin).max())


@pytest.mark.parametrize("kernel", [LucyKernel(0.5), GaussianKernel(0.5, cutoff=2.5)], ids=["lucy", "gaussian-5w"])
def test_static_pile_stress_carries_the_weight_above(kernel):
    r"""int sigma_yy(x, y0) dx = g M_above(y0) in a static pile between frictionless walls.

    Derivation. d/ds phi(r - X - s a) = -a . grad phi, so the divergence of one record's contact
    stress -F_a a_b int_0^1 phi(r - X - s a) ds is F_a [phi(r - p) - phi(r - X)]: the two records of a
    grain-grain contact cancel at the contact point p, a wall contact leaves F phi(r - p), and
    div sigma^c = sum_wall F phi(r - p_c) - sum_b F_b phi(r - X_b), F_b the net contact force on
    body b. Integrate the y component over all x (the x-derivative integrates to zero) and over
    y > y0, above the floor's contacts (y0 > cut-off): the frictionless side walls add no F_y, and

        int sigma_yy(x, y0) dx = sum_b F_b^y Phi(y_b - y0) = g M_above(y0) at rest (F_b^y = m_b g),

    with M_above(y0) = int_{y > y0} rho the coarse-grained mass above y0. Tolerance: the residual
    forces sum_b |F_b^y - m_b g|, plus the quadrature error of the two grid integrals (estimated by
    the difference between the trapezoidal and Simpson's rules on the same samples). That estimate
    needs a smooth integrand: the Gaussian is cut at 5 w here, where its jump (e^-12.5) is negligible;
    cut at 3 w, its jump of 1 % makes grid integrals first order in the spacing.
    """
    sim = settled_scene("frictionless", "numpy")
    w, h, k = 0.5, 0.05, kernel
    x = np.arange(-k.cutoff - 0.5, 7.0 + k.cutoff + 0.5, h)
    y = np.arange(-k.cutoff - 0.5, sim.state.q[1].max() + k.cutoff + 0.5, h)
    cg = coarse_grain(sim, x, y, w, kernel=kernel, kinetic="none")
    residual = np.abs(sim.forces()[1] - sim.state.mass * GRAVITY).sum()
    for y0 in (k.cutoff + 0.2, k.cutoff + 1.0, k.cutoff + 2.0):
        iy = int(np.searchsorted(y, y0))
        line_t = trapezoid(cg.contact_stress[1, 1, iy], x)
        line_s = simpson(cg.contact_stress[1, 1, iy], x=x)
        col_t = trapezoid(cg.density[iy:], x, axis=-1)
        mass_t, mass_s = trapezoid(col_t, y[iy:]), simpson(simpson(cg.density[iy:], x=x, axis=-1), x=y[iy:])
        tol = residual + abs(line_t - line_s) + GRAVITY * abs(mass_t - mass_s) + 1e-9 * line_t
        assert abs(line_s - GRAVITY * mass_s) <= tol, (y[iy], line_s, GRAVITY * mass_s, tol)
        assert tol < 2e-3 * line_s                                  # the check is sharp


def test_line_integral_of_a_gaussian_matches_the_closed_form():
    r"""Two disks pressed along x: sigma_xx(r) = F l int_0^1 phi(r - X_0 - s l e_x) ds, a Gaussian in closed form.

    With phi = exp(-r^2 / 2 w^2) / (2 pi w^2) (a cut-off far out, 8 w), the integral is
    exp(-dy^2 / 2 w^2) / (2 pi w^2) * w sqrt(pi / 2) / l * [erf(dx / sqrt2 w) - erf((dx - l) / sqrt2 w)].
    Gauss-Legendre with 8 nodes per half-branch reproduces it to 1e-9 of its peak; one node does not.
    """
    l, F, w = 0.98, 1e4 * 0.02, 0.3
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.0), gravity=(0.0, 0.0))
    sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [l, 0.0]])
    g = np.linspace(-2.0, 3.0, 51)
    kern = GaussianKernel(w, cutoff=8 * w)
    cg = coarse_grain(sim, g, g - 0.5, kernel=kern, quadrature=8)
    X, Y = np.meshgrid(g, g - 0.5)
    exact = F * l * np.exp(-Y ** 2 / (2 * w * w)) / (2 * math.pi * w * w) * w * math.sqrt(math.pi / 2) / l * (
        erf(X / (math.sqrt(2) * w)) - erf((X - l) / (math.sqrt(2) * w)))
    exact /= -math.expm1(-32.0)                                    # the kernel's renormalisation over r < 8 w
    err = np.abs(cg.contact_stress[0, 0] - exact).max() / exact.max()
    assert err < 1e-9
    np.testing.assert_allclose(cg.contact_stress[1, 1], 0.0, atol=1e-12 * exact.max())
    coarse = coarse_grain(sim, g, g - 0.5, kernel=kern, quadrature=1)
    assert np.abs(coarse.contact_stress[0, 0] - exact).max() / exact.max() > 1e3 * err


def test_a_uniform_translation_has_no_kinetic_stress():
    """All bodies moving with the same velocity u: V = u wherever rho > 0, sigma^k = 0; raw: rho u u."""
    sim = settled_scene("frictional", "numpy")
    u = np.array([0.7, -0.3])
    sim.state.v[:2] = u[:, None]
    x, y = grid(sim, 0.2, 2.0)
    cg = coarse_grain(sim, x, y, 0.5)
    inside = cg.density > 1e-6 * cg.density.max()
    np.testing.assert_allclose(cg.velocity[:, inside], np.broadcast_to(u[:, None], (2, inside.sum())), rtol=1e-9)
    assert np.abs(cg.kinetic_stress).max() <= 1e-9 * cg.density.max() * u @ u
    raw = coarse_grain(sim, x, y, 0.5, kinetic="raw")
    np.testing.assert_allclose(raw.kinetic_stress, np.einsum("a,b,ij->abij", u, u, cg.density), atol=1e-12)
    assert cg.pressure.shape == cg.shear.shape == cg.speed.shape == cg.density.shape


def test_kernels_are_normalised_with_the_stated_width():
    """int phi = 1 and the variance per axis is w^2 (Lucy: c = w sqrt(56/5)); checked on a fine grid."""
    for k in (LucyKernel(0.4), GaussianKernel(0.4, cutoff=10 * 0.4)):
        g = np.linspace(-k.cutoff, k.cutoff, 801)
        X, Y = np.meshgrid(g, g)
        phi = k(X ** 2 + Y ** 2)
        h = g[1] - g[0]
        assert phi.sum() * h * h == pytest.approx(1.0, rel=1e-5)
        assert (phi * X ** 2).sum() * h * h == pytest.approx(0.16, rel=1e-4)


def test_bad_input_names_the_parameter():
    sim = settled_scene("frictional", "numpy")
    g = np.linspace(0.0, 5.0, 11)
    with pytest.raises(GranularError, match="x must be a 1D array"):
        coarse_grain(sim, g[::-1], g, 0.5)
    with pytest.raises(GranularError, match="kernel must be one of"):
        coarse_grain(sim, g, g, 0.5, kernel="box")
    with pytest.raises(GranularError, match="width is required"):
        coarse_grain(sim, g, g)
    with pytest.raises(GranularError, match="width must be > 0"):
        coarse_grain(sim, g, g, -1.0)
    with pytest.raises(GranularError, match="quadrature must be an int"):
        coarse_grain(sim, g, g, 0.5, quadrature=0)
    with pytest.raises(GranularError, match="cut-off follows from the width"):
        coarse_grain(sim, g, g, 0.5, kernel="lucy", cutoff=2.0)
    with pytest.raises(GranularError, match="kinetic must be one of"):
        coarse_grain(sim, g, g, 0.5, kinetic="hot")


def test_field_figures(tmp_path):
    """draw_field labels its axes and colour bar in units; figure_pile_stress writes the PNG; bad names are refused."""
    import matplotlib

    matplotlib.use("Agg")
    from granular.plotting import pyplot
    from granular.plotting_fields import draw_field, figure_pile_stress

    sim = settled_scene("frictional", "numpy")
    x, y = grid(sim, 0.2, 2.0)
    cg = coarse_grain(sim, x, y, 0.5)
    fig, ax = pyplot().subplots()
    mesh = draw_field(ax, cg, "syy", scale=2.0, unit="σ", stress_label="m g / d", stress_unit=10.0)
    assert ax.get_xlabel() == "x / σ" and mesh.colorbar.ax.get_ylabel() == "σ_yy / (m g / d)"
    np.testing.assert_allclose(mesh.get_array().max(), cg.stress[1, 1].max() / 10.0)
    with pytest.raises(GranularError, match="quantity must be one of"):
        draw_field(ax, cg, "temperature")
    pyplot().close(fig)
    out = tmp_path / "pile.png"
    fig = figure_pile_stress(sim, out, width=0.5)
    assert out.stat().st_size > 10_000 and fig.axes[1].get_ylabel() == "floor load / (m g / d)"
    pyplot().close(fig)


def test_time_average_counts_temporal_fluctuations_as_kinetic_stress():
    r"""One disk seen at +u and at -u: each snapshot has no kinetic stress (v' = v - V = 0 where it is),
    but about the time-averaged flow V = 0 it has rho u u: the average of the two snapshots' m v v phi."""
    from granular.analysis.coarse_grain import FieldRecorder

    sim = Simulation(law=LinearSpringDashpot(), gravity=(0.0, 0.0))
    sim.add_grains(Disk(1.0, mass=2.0), [[0.0, 0.0]])
    g = np.linspace(-2.0, 2.0, 41)
    rec = FieldRecorder(g, g, width=0.4)
    u = np.array([0.6, -0.8])
    for sign in (1.0, -1.0):
        sim.state.v[:2, 0] = sign * u
        snap = coarse_grain(sim, g, g, 0.4)
        assert np.abs(snap.kinetic_stress).max() <= 1e-12 * snap.density.max()
        rec(sim)
    mean = rec.mean()
    np.testing.assert_allclose(mean.density, snap.density)
    np.testing.assert_allclose(mean.velocity, 0.0, atol=1e-12)
    np.testing.assert_allclose(mean.kinetic_stress, np.einsum("a,b,ij->abij", u, u, snap.density), rtol=1e-12,
                               atol=1e-15)
    with pytest.raises(GranularError, match="nothing recorded yet"):
        FieldRecorder(g, g, width=0.4).mean()

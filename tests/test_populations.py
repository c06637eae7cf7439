r"""Polydisperse disks: the diameter distributions, disk_population, the time step of a mixture, a bidisperse pour.

Oracles
-------
* the moments :math:`\langle d^k\rangle` of the uniform and log-normal distributions from
  :mod:`scipy.stats` (numerical, independent of the closed forms under test);
* the statistics of a sample: the sample mean lies within a few standard errors
  :math:`\sigma/\sqrt n` of the mean, and the sample variance within a few of
  :math:`\sqrt{(\mu_4 - \sigma^4 (n-3)/(n-1))/n}`, with the fourth central moment
  :math:`\mu_4 = m_4 - 4 m_3 m_1 + 6 m_2 m_1^2 - 3 m_1^4` from the raw moments (a standard result);
  a Kolmogorov-Smirnov test against the scipy distribution;
* the disk's mass :math:`\rho\pi d^2/4` and inertia :math:`m d^2/8` (a uniform disk);
* the time step of a linear spring :math:`k` (derived in :func:`test_bidisperse_dt_is_the_small_grains_dt`) and
  the measured duration of two-disk collisions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from granular import FlatWall, Simulation
from granular.contact_laws import HertzMindlin, LinearSpringDashpot
from granular.engine.compiled import numba_available
from granular.errors import GranularError
from granular.grains import (BidisperseDiameters, DiameterDistribution, Disk, LogNormalDiameters, UniformDiameters,
                             dimer_population, disk_population)
from granular.protocols.base import RestCriterion, kinetic_energy_per_grain
from granular.protocols.pour import Pour

needs_numba = pytest.mark.skipif(not numba_available()[0], reason="the compiled engine needs Numba")

N_SAMPLE = 20_000
#: standard errors allowed between a sample statistic and its expectation (two-sided p ~ 6e-7 each)
N_SE = 5.0


def scipy_of(dist: DiameterDistribution):
    """The same distribution as a frozen scipy.stats distribution (an independent oracle)."""
    if isinstance(dist, UniformDiameters):
        return stats.uniform(loc=dist.minimum, scale=dist.maximum - dist.minimum)
    if isinstance(dist, LogNormalDiameters):
        return stats.lognorm(s=dist.sigma, scale=math.exp(dist.mu))
    raise TypeError(dist)


def variance_standard_error(dist: DiameterDistribution, n: int) -> float:
    m1, m2, m3, m4 = (dist.moment(k) for k in (1, 2, 3, 4))
    mu4 = m4 - 4 * m3 * m1 + 6 * m2 * m1 ** 2 - 3 * m1 ** 4
    var = dist.variance
    return math.sqrt((mu4 - var ** 2 * (n - 3) / (n - 1)) / n)


uniforms = st.builds(lambda a, w: UniformDiameters(a, a * (1 + w)),
                     st.floats(1e-3, 1e3), st.floats(1e-3, 2.0))
lognormals = st.builds(LogNormalDiameters, st.floats(1e-3, 1e3), st.floats(0.01, 1.0))
bidisperse = st.builds(BidisperseDiameters, st.floats(1e-3, 1e3), st.floats(1.0, 5.0), st.floats(0.0, 1.0))


# ====================================================================== moments and formulas
@given(dist=st.one_of(uniforms, lognormals), k=st.integers(0, 4))
def test_moments_match_scipy(dist, k):
    assert dist.moment(k) == pytest.approx(scipy_of(dist).moment(k), rel=1e-9)


@given(dist=st.one_of(uniforms, lognormals))
def test_mean_and_variance_match_scipy(dist):
    ref = scipy_of(dist)
    assert dist.mean == pytest.approx(ref.mean(), rel=1e-12)
    assert dist.variance == pytest.approx(ref.var(), rel=1e-9, abs=1e-12 * dist.mean ** 2)


@given(dist=lognormals)
def test_lognormal_is_given_by_its_mean_and_polydispersity(dist):
    assert dist.mean == pytest.approx(dist._mean, rel=1e-12)
    assert dist.polydispersity == pytest.approx(dist._poly, rel=1e-9)
    assert dist.median == pytest.approx(dist.mean / math.sqrt(1 + dist._poly ** 2), rel=1e-12)


@given(dist=bidisperse)
def test_bidisperse_formulas_are_the_two_point_distribution(dist):
    f, ds, lam = dist.fraction, dist.diameter, dist.size_ratio
    assert dist.mean == pytest.approx(ds * (f + (1 - f) * lam), rel=1e-12)
    assert dist.variance == pytest.approx(f * (1 - f) * (lam - 1) ** 2 * ds ** 2, rel=1e-9, abs=1e-12 * ds ** 2)
    assert dist.mean_area == pytest.approx(math.pi / 4 * (f * ds ** 2 + (1 - f) * (lam * ds) ** 2), rel=1e-12)


# ====================================================================== samples
@pytest.mark.parametrize("dist", [UniformDiameters(0.8, 1.2), UniformDiameters(1.0, 3.0),
                                  LogNormalDiameters(1.0, 0.1), LogNormalDiameters(2.0, 0.3),
                                  LogNormalDiameters(1.0, 0.6)], ids=repr)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sample_mean_and_variance_within_standard_errors(dist, seed):
    d = dist(np.random.default_rng(seed), N_SAMPLE)
    assert abs(d.mean() - dist.mean) < N_SE * dist.std / math.sqrt(N_SAMPLE)
    assert abs(d.var(ddof=1) - dist.variance) < N_SE * variance_standard_error(dist, N_SAMPLE)
    assert stats.kstest(d, scipy_of(dist).cdf).pvalue > 1e-6


@given(dist=st.one_of(uniforms, st.builds(LogNormalDiameters, st.floats(1e-3, 1e3), st.floats(0.01, 0.5))),
       seed=st.integers(0, 2 ** 32 - 1))
def test_sample_mean_within_standard_errors_for_any_parameters(dist, seed):
    d = dist(seed, 4000)
    assert abs(d.mean() - dist.mean) < N_SE * dist.std / math.sqrt(4000)
    assert d.min() >= dist.minimum and d.max() <= dist.maximum


@given(dist=bidisperse, n=st.integers(1, 500), seed=st.integers(0, 2 ** 32 - 1))
def test_bidisperse_sample_has_the_exact_number_fraction(dist, n, seed):
    d = dist(seed, n)
    small = int(np.sum(d == dist.diameter)) if dist.size_ratio > 1 else (n if dist.fraction > 0 else 0)
    if dist.size_ratio > 1:
        assert small == math.floor(dist.fraction * n + 0.5)
        assert set(np.unique(d).tolist()) <= {dist.diameter, dist.large_diameter}
    # the sample fraction is within 1/(2n) of f, so the mean within d_s (lambda - 1) / (2n)
    assert abs(d.mean() - dist.mean) <= dist.diameter * (dist.size_ratio - 1) / (2 * n) * (1 + 1e-9) + 1e-12 * dist.mean


def test_bidisperse_order_is_random_but_reproducible():
    b = BidisperseDiameters(1.0, 1.4, 0.5)
    a1, a2, c = b(7, 100), b(np.random.default_rng(7), 100), b(8, 100)
    assert np.array_equal(a1, a2) and not np.array_equal(a1, c)
    assert not np.array_equal(a1, np.sort(a1))          # not sorted: small and large are mixed


@pytest.mark.parametrize("dist", [BidisperseDiameters(), UniformDiameters(0.5, 1.5), LogNormalDiameters()], ids=repr)
def test_populations_are_reproducible_and_leave_global_state_alone(dist):
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a = [g.diameter for g in disk_population(200, dist, rng=11)]
    b = [g.diameter for g in disk_population(200, dist, rng=np.random.default_rng(11))]
    c = [g.diameter for g in disk_population(200, dist, rng=12)]
    assert a == b and a != c
    assert np.array_equal(np.random.get_state()[1], before)


# ====================================================================== disk_population
def test_mass_and_inertia_scale_with_the_diameter():
    rho = 2.5
    disks = disk_population(500, UniformDiameters(0.5, 2.0), rng=4, density=rho)
    d = np.array([g.diameter for g in disks])
    m = np.array([g.mass for g in disks])
    inertia = np.array([g.inertia for g in disks])
    np.testing.assert_allclose(m, rho * math.pi * d ** 2 / 4, rtol=1e-12)
    np.testing.assert_allclose(inertia, m * d ** 2 / 8, rtol=1e-12)
    small, large = disk_population(2, BidisperseDiameters(1.0, 1.4, 0.5), rng=0)[:2]
    if small.diameter > large.diameter:
        small, large = large, small
    assert large.mass / small.mass == pytest.approx(1.4 ** 2, rel=1e-12)
    assert large.inertia / small.inertia == pytest.approx(1.4 ** 4, rel=1e-12)


def test_equal_diameters_share_one_template():
    disks = disk_population(10_000, BidisperseDiameters(1.0, 1.4, 0.3), rng=1, material=2)
    assert len({id(g) for g in disks}) == 2 and all(g.material == 2 for g in disks)
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), gravity=(0.0, 0.0))
    sim.add_grains(disks[:50], np.column_stack([np.arange(50) * 2.0, np.zeros(50)]))
    assert len(sim.grains) == 2


def test_a_distribution_is_a_dimer_diameter_distribution():
    mix = BidisperseDiameters(1.0, 1.5, 0.5)
    dimers = dimer_population(100, "C", elongation=0.3, diameter_distribution=mix, rng=3)
    sizes = np.array([g.diameters for g in dimers])
    assert set(np.unique(sizes).tolist()) == {1.0, 1.5} and int(np.sum(sizes == 1.0)) == 100


def test_user_callable_is_accepted_and_checked():
    disks = disk_population(5, lambda rng, size: rng.uniform(1.0, 2.0, size), rng=0)
    assert all(1.0 <= g.diameter <= 2.0 for g in disks) and all(isinstance(g, Disk) for g in disks)
    with pytest.raises(GranularError, match=r"diameters.*> 0"):
        disk_population(5, lambda rng, size: -np.ones(size), rng=0)
    with pytest.raises(GranularError, match=r"shape \(n\)|shape \(5\)"):
        disk_population(5, lambda rng, size: np.ones(size + 1), rng=0)


@pytest.mark.parametrize("make, match", [
    (lambda: BidisperseDiameters(size_ratio=0.5), r"size_ratio must be >= 1.*size_ratio=2 with diameter=0.5"),
    (lambda: BidisperseDiameters(size_ratio=-1.0), r"size_ratio must be > 0"),
    (lambda: BidisperseDiameters(fraction=1.5), r"fraction must be in \[0, 1\].*got 1.5"),
    (lambda: BidisperseDiameters(fraction=-0.1), r"fraction must be >= 0"),
    (lambda: BidisperseDiameters(diameter=0.0), r"diameter must be > 0"),
    (lambda: BidisperseDiameters(diameter="1"), r"diameter must be > 0 and finite \(a real number\)"),
    (lambda: UniformDiameters(2.0, 1.0), r"maximum must be >= minimum.*swap"),
    (lambda: UniformDiameters(0.0, 1.0), r"minimum must be > 0"),
    (lambda: UniformDiameters(1.0, math.inf), r"maximum must be > 0 and finite"),
    (lambda: LogNormalDiameters(polydispersity=0.0), r"polydispersity must be > 0.*for one size use Disk"),
    (lambda: LogNormalDiameters(polydispersity=1.5), r"polydispersity must be <= 1.0.*got 1.5"),
    (lambda: LogNormalDiameters(mean=-1.0), r"mean must be > 0"),
    (lambda: BidisperseDiameters().moment(-1), r"k must be an integer >= 0"),
    (lambda: BidisperseDiameters().moment(1.5), r"k must be an integer >= 0"),
    (lambda: BidisperseDiameters().sample(0, -1), r"size must be an integer"),
    (lambda: BidisperseDiameters().sample(None, 3), r"rng must be a numpy.random.Generator or an int seed"),
    (lambda: disk_population(3, BidisperseDiameters()), r"disk_population: rng must be given"),
    (lambda: disk_population(-1, BidisperseDiameters(), rng=0), r"n must be an integer in \[0"),
    (lambda: disk_population(2.0, BidisperseDiameters(), rng=0), r"n must be an integer"),
    (lambda: disk_population(3, 1.0, rng=0), r"diameters must be a DiameterDistribution or a callable"),
    (lambda: disk_population(3, BidisperseDiameters(), rng=0, mass=1.0), r"\['mass'\].*pass density="),
    (lambda: disk_population(3, BidisperseDiameters(), rng=0, density=-1.0), r"Disk: density must be > 0"),
])
def test_bad_input_is_refused_with_a_clear_error(make, match):
    with pytest.raises(GranularError, match=match):
        make()


def test_equality_and_repr():
    assert BidisperseDiameters(1.0, 1.4, 0.5) == BidisperseDiameters(1, 1.4, 0.5)
    assert BidisperseDiameters(1.0, 1.4, 0.5) != BidisperseDiameters(1.0, 1.4, 0.4)
    assert repr(UniformDiameters(1, 2)) == "UniformDiameters(minimum=1.0, maximum=2.0)"
    assert eval(repr(LogNormalDiameters(1.0, 0.2))) == LogNormalDiameters(1.0, 0.2)


# ====================================================================== the time step follows the smallest grain
def scene(disks, law, seed=0):
    """A floor and ``disks`` on a row, far apart (the advisor reads the templates, not the places)."""
    sim = Simulation(law=law, walls=[FlatWall((-1.0, 0.0), (4.0 * len(disks), 0.0))])
    sim.add_grains(disks, np.column_stack([np.arange(len(disks)) * 3.0, np.full(len(disks), 2.0)]))
    return sim


@pytest.mark.parametrize("ratio", [1.2, 1.4, 3.0])
def test_bidisperse_dt_is_the_small_grains_dt(ratio):
    r"""Derivation: for a linear spring :math:`k` the pair :math:`(i, j)` oscillates at
    :math:`\omega_{ij}^2 = k(1/m_i + 1/m_j)`. With :math:`m_l = \lambda^2 m_s > m_s`,
    :math:`\omega_{ss}^2 = 2k/m_s > \omega_{sl}^2 = k(1 + \lambda^{-2})/m_s > \omega_{ll}^2`, so the
    stiffest contact is small-small and the recommended step is :math:`f\pi/\omega_{ss} =
    f\pi\sqrt{m_s/2k}` (the grain-wall contact, :math:`\sqrt{k/m_s}`, is softer and the stability cap
    :math:`0.8\cdot 2/\omega_{ss}` does not bind at :math:`f = 0.0283`): the small grains' own step."""
    k = 1e4
    law = LinearSpringDashpot(stiffness=k, damping=0.0)
    mix = disk_population(40, BidisperseDiameters(1.0, ratio, 0.5), rng=2)
    small = [g for g in mix if g.diameter == 1.0]
    sim_mix, sim_small = scene(mix, law), scene(small, law)
    m_s = small[0].mass
    expected = sim_mix.dt_fraction * math.pi * math.sqrt(m_s / (2 * k))
    assert sim_mix.recommended_dt() == sim_small.recommended_dt()
    assert sim_mix.recommended_dt() == pytest.approx(expected, rel=1e-14)
    dt_max, kind, omega0, zeta, limit = sim_mix.advisor.stable_dt()
    assert kind == "grain-grain" and omega0 == pytest.approx(math.sqrt(2 * k / m_s), rel=1e-14)
    large = [g for g in mix if g.diameter != 1.0]
    assert scene(large, law).recommended_dt() == pytest.approx(expected * ratio, rel=1e-12)   # m ~ d^2


@pytest.mark.parametrize("dist", [UniformDiameters(0.5, 1.5), LogNormalDiameters(1.0, 0.3)], ids=repr)
def test_polydisperse_dt_is_set_by_the_smallest_disk(dist):
    """Any mixture: the step of the scene is the step of its smallest disk alone (linear and Hertz laws)."""
    disks = disk_population(30, dist, rng=5)
    smallest = min(disks, key=lambda g: g.diameter)
    for law in (LinearSpringDashpot(stiffness=1e4), HertzMindlin(stiffness=1e6)):
        assert scene(disks, law).recommended_dt() == scene([smallest, smallest], law).recommended_dt()


def contact_duration(d1: float, d2: float, k: float) -> tuple[float, float]:
    """Measured duration of a head-on collision of disks ``d1``, ``d2`` (undamped linear spring), and the step."""
    law = LinearSpringDashpot(stiffness=k, damping=0.0)
    sim = Simulation(law=law, gravity=(0.0, 0.0), engine="numpy")
    gap = 0.01
    sim.add_grains([Disk(d1), Disk(d2)], [[0.0, 0.0], [0.5 * (d1 + d2) + gap, 0.0]],
                   velocities=[[0.5, 0.0], [-0.5, 0.0]])
    sim.dt = sim.recommended_dt() if d1 == d2 else sim.dt
    touching = []
    sim.attach(lambda s: touching.append(float(np.diff(s.state.q[0])[0]) < 0.5 * (d1 + d2)), every=1)
    sim.run(until=2 * gap + 3.0 * math.pi / math.sqrt(k * (1 / sim.grains[0].mass + 1 / sim.grains[-1].mass)))
    return sum(touching) * sim.dt, sim.dt


def test_the_small_pair_has_the_shortest_contact():
    """The advisor's choice, measured: two small disks collide for :math:`\\pi\\sqrt{m_s/2k}`, shorter than
    a small disk meeting a large one, :math:`\\pi/\\sqrt{k(1/m_s + 1/m_l)}`."""
    k = 1e4
    t_ss, dt = contact_duration(1.0, 1.0, k)
    t_sl, _ = contact_duration(1.0, 1.4, k)
    m_s, m_l = Disk(1.0).mass, Disk(1.4).mass
    assert t_ss == pytest.approx(math.pi * math.sqrt(m_s / (2 * k)), abs=2 * dt)
    assert t_sl == pytest.approx(math.pi / math.sqrt(k * (1 / m_s + 1 / m_l)), abs=2 * dt)
    assert t_ss < t_sl


# ====================================================================== a bidisperse pour on two engines
def pour_bidisperse(engine: str):
    law = LinearSpringDashpot(stiffness=1e4, damping=30.0, friction=0.5)
    walls = [FlatWall((0, 0), (16, 0), name="floor"), FlatWall((0, 0), (0, 40), name="left"),
             FlatWall((16, 0), (16, 40), name="right")]
    sim = Simulation(law=law, walls=walls, engine=engine)
    disks = disk_population(200, BidisperseDiameters(1.0, 1.4, 0.5), rng=7)
    rep = Pour(disks, region=(0.1, 15.9, 0.1, 39.0), rng=3, rest=RestCriterion(threshold=1e-3)).execute(sim)
    return sim, disks, rep


@pytest.mark.parametrize("engine", ["numpy", pytest.param("compiled", marks=needs_numba)])
def test_bidisperse_pour_settles(engine):
    sim, disks, rep = pour_bidisperse(engine)
    assert rep.completed, rep.message
    assert sim.engine_report()["engine"] == engine
    assert sim.state.n_bodies == 200 and kinetic_energy_per_grain(sim) < 1e-3
    d = np.array([g.diameter for g in disks])
    x, y = sim.state.q[0], sim.state.q[1]
    r = 0.9 * 0.5 * d                                    # inside the box, up to a 10 % overlap with the walls
    assert np.all(x > r) and np.all(x < 16 - r) and np.all(y > r)
    # the pile holds its area: 200 disks of mean area pi <d^2>/4 fill a 16-wide box to a height
    # H = N <a> / (16 phi); a settled 2D pile has 0.75 < phi < 0.91 (random loose .. hexagonal)
    area = 200 * BidisperseDiameters(1.0, 1.4, 0.5).mean_area
    top = float(np.max(y + 0.5 * d))
    assert area / (16 * 0.91) < top < area / (16 * 0.75) + 1.4
    # the mixture is still half small, half large, and no two disks overlap by more than a few per cent:
    # the weight W = rho g N <a> = 2281 on the ~16/<d> = 13 floor grains, W / (13 k) = 0.018 of a
    # diameter, twice that on a force chain
    assert int(np.sum(d == 1.0)) == 100
    q = np.column_stack([x, y])
    dist = np.linalg.norm(q[:, None] - q[None], axis=-1) + np.eye(200) * 1e9
    assert np.min(dist / (0.5 * (d[:, None] + d[None]))) > 1 - 2 * 0.018 - 0.01

"""freud wrappers (granular.analysis.order) on analytic cases; the force network and its figure."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from granular import GranularError

PHI_HEX = np.pi / (2.0 * np.sqrt(3.0))       # touching disks on a triangular lattice


def triangular(nx=10, ny=10, a=1.0, x0=0.0, y0=0.0):
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = x0 + a * (i + 0.5 * (j % 2))
    y = y0 + a * np.sqrt(3.0) / 2.0 * j
    return x.ravel(), y.ravel(), (nx * a, ny * a * np.sqrt(3.0) / 2.0)


# ---------------------------------------------------------------------------------------- freud
@pytest.fixture(scope="module")
def order():
    pytest.importorskip("freud", reason="the freud wrappers need freud-analysis: pip install 'granular[io]'")
    from granular.analysis import order
    return order


@pytest.mark.parametrize("a, x0, y0", [(1.0, 0.0, 0.0), (1e-3, 0.01, 0.002), (2.5, -7.0, 3.0)])
def test_psi6_is_one_on_a_triangular_lattice(order, a, x0, y0):
    x, y, box = triangular(a=a, x0=x0, y0=y0)
    psi = order.hexatic_order(x, y, box=box, origin=(x0, y0))
    np.testing.assert_allclose(np.abs(psi), 1.0, atol=1e-6)


def test_psi6_of_a_rotated_lattice_has_the_rotation_as_phase(order):
    x, y, box = triangular(16, 16)
    inner = (x > 4) & (x < 12) & (y > 4) & (y < 10)
    th = 0.1                                       # rotate, open boundaries: the interior is still perfect
    xr, yr = np.cos(th) * x - np.sin(th) * y, np.sin(th) * x + np.cos(th) * y
    psi = order.hexatic_order(xr, yr)
    np.testing.assert_allclose(np.abs(psi[inner]), 1.0, atol=1e-5)
    np.testing.assert_allclose(np.angle(psi[inner]) / 6.0, th, atol=1e-5)


def test_psi6_is_small_for_random_points(order):
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 30, (2, 900))
    psi = order.hexatic_order(x, y, box=(30.0, 30.0))
    assert abs(np.mean(psi)) < 0.1 and np.mean(np.abs(psi)) < 0.6


@pytest.mark.parametrize("a", [1.0, 1e-3])
def test_voronoi_packing_fraction_of_touching_disks(order, a):
    x, y, box = triangular(a=a)
    phi = order.voronoi_packing_fraction(x, y, 0.5 * a, box=box)
    np.testing.assert_allclose(phi, PHI_HEX, rtol=2e-6)
    # half-size disks on the same lattice: a quarter of it
    np.testing.assert_allclose(order.voronoi_packing_fraction(x, y, 0.25 * a, box=box), PHI_HEX / 4, rtol=2e-6)


def test_voronoi_open_boundaries_leave_open_cells_out(order):
    x, y, _ = triangular(12, 12)
    phi = order.voronoi_packing_fraction(x, y, 0.5)
    closed = np.isfinite(phi)
    i, j = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
    i, j = i.ravel(), j.ravel()
    hull = (j == 0) | (j == 11) | ((i == 0) & (j % 2 == 0)) | ((i == 11) & (j % 2 == 1))   # unbounded cells
    assert not np.any(closed & hull) and np.all(closed[~hull])
    inner = (i > 0) & (i < 11) & (j > 0) & (j < 11)             # (cells next to the hull are closed, distorted)
    np.testing.assert_allclose(phi[inner], PHI_HEX, rtol=2e-6)
    # a ring of extra points (walls) closes the edge cells
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    ring = np.column_stack([5.75 + 12 * np.cos(t), 4.8 + 12 * np.sin(t)])
    assert np.all(np.isfinite(order.voronoi_packing_fraction(x, y, 0.5, extra_points=ring)))


def test_rdf_first_peak_and_ideal_gas(order):
    x, y, box = triangular(20, 20)
    r, g = order.radial_distribution(x, y, r_max=3.0, bins=64, box=box)
    assert abs(r[np.argmax(g)] - 1.0) < 3.0 / 64
    assert np.all(g[r < 0.9] == 0)
    rng = np.random.default_rng(2)
    x, y = rng.uniform(0, 40, (2, 4000))
    r, g = order.radial_distribution(x, y, r_max=5.0, bins=10, box=(40.0, 40.0))
    np.testing.assert_allclose(g, 1.0, atol=0.1)                 # an ideal gas: g = 1
    r, g = order.radial_distribution(x, y, r_max=2.0, bins=4)    # open: normalised by the bounding box
    np.testing.assert_allclose(g, 1.0, atol=0.15)


def test_errors_name_the_parameter(order, monkeypatch):
    x, y, box = triangular()
    with pytest.raises(GranularError, match=r"r_max = 9.0 exceeds half .* r_max <= min\(Lx, Ly\) / 2"):
        order.radial_distribution(x, y, r_max=9.0, box=box)
    with pytest.raises(GranularError, match="neighbors must be a positive int, got 0"):
        order.hexatic_order(x, y, neighbors=0)
    with pytest.raises(GranularError, match="box"):
        order.hexatic_order(x, y, box=(1.0, -1.0))
    with pytest.raises(GranularError, match="y"):
        order.hexatic_order(x, y[:-1])
    monkeypatch.setitem(sys.modules, "freud", None)
    with pytest.raises(GranularError, match=r"needs the freud-analysis package.*granular\[io\]"):
        order.hexatic_order(x, y)


# ---------------------------------------------------------------------------------------- force chains
def test_force_network_balances_the_weight():
    """A column of disks on a flat floor: f_n at the floor = the column's weight; from a frame too."""
    from granular import Disk, FlatWall, LinearSpringDashpot, Simulation
    from granular.analysis.forces import ForceNetwork, force_network

    sim = Simulation(law=LinearSpringDashpot(stiffness=1e5, damping=50.0, friction=0.0),
                     walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")], gravity=(0.0, -10.0))
    sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.5 + 1.01 * k] for k in range(4)])
    sim.run(until=6.0)                         # (a column's slowest mode takes its time)
    net = force_network(sim)
    floor = net.kind == "floor"
    assert floor.sum() == 1 and net.grain_grain.sum() == 3
    np.testing.assert_allclose(net.normal[floor], 40.0, rtol=1e-4)
    np.testing.assert_allclose(np.sort(net.normal[net.grain_grain]), [10.0, 20.0, 30.0], rtol=1e-4)
    assert abs(net.y1[floor][0]) < 1e-12 and len(force_network(sim, walls=False)) == 3
    back = ForceNetwork.from_dict(json.loads(json.dumps(net.to_dict())))
    np.testing.assert_array_equal(back.normal, net.normal)
    with pytest.raises(GranularError, match="expected the dict of ForceNetwork.to_dict"):
        ForceNetwork.from_dict({"x0": []})


def test_force_chain_figure(tmp_path):
    from granular.experiments import run_repose
    from granular.plotting_forces import figure_force_chains
    from granular.experiments.presets import PaperScene

    scene = PaperScene(n_grains=8, box_width=5.0, floor_length=12.0, max_time=0.05, rest_threshold=1e-2)
    res = run_repose(scene, 1)
    nets = res["force_networks"]
    assert len(nets["settled"]["normal"]) > 0 and len(nets["pile"]["normal"]) > 0
    json.dumps(res["force_networks"])
    fig = figure_force_chains(res, tmp_path / "forces.png")
    assert (tmp_path / "forces.png").stat().st_size > 10_000 and fig is not None
    with pytest.raises(GranularError, match="has no force_networks"):
        figure_force_chains({"parameters": res["parameters"]})

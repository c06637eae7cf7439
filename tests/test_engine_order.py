"""The compiled engine's space order (granular.engine.order): invisible to users, same physics, bit-exact restarts."""

from __future__ import annotations

import numpy as np
import pytest

from granular import Dimer, Disk, FlatWall, LinearSpringDashpot, Simulation
from granular.integrators import Gear5
from granular.checkpoint import load_checkpoint, save_checkpoint
from granular.engine import numba_available
from granular.engine.order import BodyOrder, cell_order, sorted_order
from granular.errors import GranularError

compiled = pytest.mark.skipif(not numba_available()[0], reason="needs Numba")

N = 300                                      # bodies of the test piles (a 20 x 15 block)
SHUFFLE = np.random.default_rng(3).permutation(N)


# ------------------------------------------------------------------------------------------ order.py alone
def test_cell_order_is_a_stable_permutation_by_cell():
    rng = np.random.default_rng(0)
    xy = rng.uniform(0.0, 10.0, (500, 2))
    for curve in ("rows", "morton"):
        p = cell_order(xy, 1.0, curve)
        assert sorted(p.tolist()) == list(range(500))
        c = np.floor((xy[p] - xy.min(axis=0)) / 1.0).astype(int)
        if curve == "rows":
            key = c[:, 1] * (c[:, 0].max() + 1) + c[:, 0]
            assert np.all(np.diff(key) >= 0)
        same = np.flatnonzero(np.all(c[1:] == c[:-1], axis=1))   # within a cell: user order (ties stable)
        assert np.all(p[same + 1] > p[same])
    # the cells come in the same sequence whatever order the bodies were in
    shuffle = rng.permutation(500)
    cells = lambda pts: np.floor((pts - xy.min(axis=0)) / 1.0).astype(int).tolist()   # noqa: E731
    assert cells(xy[shuffle][cell_order(xy[shuffle], 1.0)]) == cells(xy[cell_order(xy, 1.0)])
    assert not np.array_equal(cell_order(xy, 1.0), np.arange(500))
    # non-finite coordinates do not break it
    xy[3] = np.nan
    assert sorted(cell_order(xy, 1.0).tolist()) == list(range(500))
    with pytest.raises(ValueError):
        cell_order(xy, 1.0, "hilbert-ish")


def test_morton_keeps_square_blocks_together():
    xy = np.array([[x, y] for y in range(4) for x in range(4)], float) + 0.5    # 4 x 4 cells, row-major
    assert cell_order(xy, 1.0, "morton").tolist() == [0, 1, 4, 5, 2, 3, 6, 7, 8, 9, 12, 13, 10, 11, 14, 15]


def test_body_order_gathers_scatters_and_keeps_sites_of_a_body_together():
    site_body = np.array([0, 0, 1, 2, 2, 2, 3])
    o = BodyOrder([2, 0, 3, 1], site_body)
    assert o.site.tolist() == [3, 4, 5, 0, 1, 6, 2]            # body 2's sites, body 0's, body 3's, body 1's
    assert np.array_equal(o.site_body, np.array([0, 0, 0, 1, 1, 2, 3]))
    assert np.array_equal(site_body[o.site], o.body[o.site_body])
    q = np.random.default_rng(1).normal(size=(5, 3, 4))
    assert np.array_equal(o.to_user(o.bodies(q)), q)          # exact round trip, any leading axes
    assert np.array_equal(o.bodies(q)[..., o.rank], q)
    assert not o.identity and BodyOrder.identity_of(4, site_body).identity
    # a pair's key is the same whichever internal site comes first, and is in user ids
    i, j = np.array([0, 3]), np.array([3, 6])
    assert np.array_equal(o.site_keys(i, j, 7), o.site_keys(j, i, 7))
    assert o.site_keys(np.array([0]), np.array([3]), 7).tolist() == [0 * 7 + 3]
    assert o.fits(4, site_body) and not o.fits(4, np.array([0, 1, 1, 2, 2, 2, 3]))
    with pytest.raises(ValueError):
        BodyOrder([0, 0, 1, 2], site_body)


def test_simulation_sort_options_are_checked():
    with pytest.raises(GranularError, match="resort_every"):
        Simulation(resort_every=0)
    with pytest.raises(GranularError, match="sort must be"):
        Simulation(sort="yes")


# ------------------------------------------------------------------------------------------ the engine
def pile(order=None, sort=True, grain=None, resort_every=2000, integrator="velocity-verlet", engine="compiled",
         speed=0.05):
    """A dense block of N grains on a floor with friction (contacts with tangential memory), bodies in ``order``."""
    rng = np.random.default_rng(0)
    xy = np.array([[1.0 * (k % 20) + 0.5, 0.999 * (k // 20) + 0.4995] for k in range(N)])
    xy += rng.uniform(-0.002, 0.002, xy.shape)
    ang = rng.uniform(0.0, 2 * np.pi, N)
    vel = rng.normal(0.0, speed, (N, 2))
    if order is not None:
        xy, ang, vel = xy[order], ang[order], vel[order]
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0, friction=0.5), integrator=integrator,
                     walls=[FlatWall((-1.0, 0.0), (22.0, 0.0), name="floor"),
                            FlatWall((-0.05, 0.0), (-0.05, 30.0), name="left")],
                     engine=engine, sort=sort, resort_every=resort_every)
    sim.add_grains(grain or Disk(1.0), xy, angles=ang, velocities=vel)
    return sim


@compiled
@pytest.mark.parametrize("grain", [Disk(1.0), Dimer(elongation=0.3, diameter=0.7)], ids=["disks", "dimers"])
def test_a_shuffled_scene_gives_the_same_forces_in_user_order(grain):
    ref = pile(grain=grain, sort=False)                       # user order = lattice order, no sorting
    mixed = pile(SHUFFLE, grain=grain)                         # shuffled, the engine sorts it
    want = ref.forces()
    got = mixed.forces()
    assert mixed.engine_order is not None and not np.array_equal(mixed.engine_order, np.arange(N))
    scale = np.abs(want).max()
    assert scale > 0 and np.abs(got - want[:, SHUFFLE]).max() <= 1e-12 * scale
    reference = pile(SHUFFLE, grain=grain, engine="reference").forces()   # and the textbook engine agrees
    assert np.abs(got - reference).max() <= 1e-12 * scale


@compiled
def test_a_shuffled_scene_runs_the_same_trajectory_and_everything_stays_in_user_order():
    """300 steps of a pile with friction: the sorted shuffled run and the unsorted lattice run agree to 1e-9
    sigma (they differ in the summation order only: rounding, amplified a little by the collisions)."""
    ref = pile(sort=False)
    mixed = pile(SHUFFLE, resort_every=100)
    ref.run(steps=300)
    mixed.run(steps=300)
    rep = mixed.engine_report()
    assert rep["body_order"] == "cells (rows)" and rep["body_sorts"] >= 1 and rep["resort_every"] == 100
    assert ref.engine_report()["body_order"] == "user" and ref.engine_order is None
    st, rs = mixed.state, ref.state
    assert np.abs(st.q - rs.q[:, SHUFFLE]).max() < 1e-9 and np.abs(st.v - rs.v[:, SHUFFLE]).max() < 1e-8
    st.update_sites()
    rs.update_sites()
    assert np.abs(st.site_pos - rs.site_pos[:, SHUFFLE]).max() < 1e-9     # (one site per body)
    assert np.array_equal(st.site_body, np.arange(N))                    # the user's arrays are untouched
    # contacts and their memory, by user site ids
    mem, mem_ref = mixed.contact_memory(), ref.contact_memory()
    inv = np.argsort(SHUFFLE)                                            # lattice index -> shuffled index
    i, j = np.divmod(mem_ref["site"][0], N)
    a, b = inv[i], inv[j]
    keys = np.minimum(a, b) * N + np.maximum(a, b)
    by = np.argsort(keys)
    touching = np.any(mem_ref["site"][1] != 0.0, axis=0)[by]
    got = dict(zip(mem["site"][0].tolist(), mem["site"][1][0].tolist()))
    want = mem_ref["site"][1][0][by]
    assert touching.sum() > 100
    assert all(abs(got.get(int(k), 0.0) - w) < 1e-9 for k, w in zip(keys[by][touching], want[touching]))
    # sim.contacts() names the same pairs, in user site ids
    c = {cs.kind: cs.contacts for cs in mixed.contacts()}["site"]
    r = {cs.kind: cs.contacts for cs in ref.contacts()}["site"]
    ri, rj = inv[r.i], inv[r.j]
    assert c.i.shape[0] > 100 and (set((np.minimum(c.i, c.j) * N + np.maximum(c.i, c.j)).tolist())
                                   == set((np.minimum(ri, rj) * N + np.maximum(ri, rj)).tolist()))


@compiled
def test_contact_memory_survives_a_resort():
    """Re-sorting every 7 steps (while the pile moves, so the order changes) keeps every contact's tangential
    spring: the run agrees with an unsorted one; dropping the memory at a re-sort would not."""
    ref = pile(SHUFFLE, sort=False)
    often = pile(SHUFFLE, resort_every=7)
    ref.run(steps=140)
    often.run(steps=140)
    assert often.engine_report()["body_sorts"] >= 3                      # the order did change, more than once
    springs = ref.contact_memory()["site"][1]
    assert np.abs(springs).max() > 1e-4                                  # (there is memory to lose)
    assert np.abs(often.state.v - ref.state.v).max() < 1e-9
    dropped = pile(SHUFFLE, sort=False)                                  # what losing it at step 70 would do
    dropped.run(steps=70)
    d = dropped.state_dict()
    d["contact_memory"] = {k: (keys, np.zeros_like(h)) for k, (keys, h) in d["contact_memory"].items()}
    dropped.load_state_dict(d)
    dropped.run(steps=70)
    assert np.abs(dropped.state.v - ref.state.v).max() > 1e-6


@compiled
@pytest.mark.parametrize("integrator", ["velocity-verlet", Gear5()], ids=["verlet", "gear5"])
def test_checkpoint_restart_is_bit_exact_with_sorting(tmp_path, integrator):
    """Saved at step 130 (between the re-sorts at 100 and 200), resumed: the uninterrupted run, bit for bit.

    The grains move fast enough that a sort at step 130 would give another order than the one in use
    (sorted at step 100): the restart must take the saved order to sum the forces as the run did."""
    a = pile(SHUFFLE, resort_every=100, integrator=integrator, speed=3.0)
    a.run(steps=320)
    b = pile(SHUFFLE, resort_every=100, integrator=integrator, speed=3.0)
    b.run(steps=130)
    assert not np.array_equal(sorted_order(b.state, b.engine_choice.compiled.sort_cell(b)).body, b.engine_order)
    path = save_checkpoint(b, tmp_path / "ck.npz")
    c = load_checkpoint(path)
    assert np.array_equal(c.engine_order, b.engine_order) and c.resort_every == 100 and c.sort
    c.run(steps=190)
    assert c.state.step == a.state.step == 320
    assert np.array_equal(a.state.q, c.state.q) and np.array_equal(a.state.v, c.state.v)


@compiled
def test_chunks_do_not_change_the_result():
    """Observers and checkpoints cut the run into chunks; the re-sorts stay at step multiples, so the result
    is the same bits as one long chunk."""
    a = pile(SHUFFLE, resort_every=50)
    a.run(steps=160)
    b = pile(SHUFFLE, resort_every=50)
    seen = []
    b.attach(lambda sim: seen.append(sim.state.q[0, 0]), every=33)
    b.run(steps=61)
    b.run(steps=99)
    assert len(seen) == 4
    assert np.array_equal(a.state.q, b.state.q) and np.array_equal(a.state.v, b.state.v)
    assert np.array_equal(a.engine_order, b.engine_order)


@compiled
def test_sort_off_runs_in_user_order_and_adding_grains_resorts():
    off = pile(SHUFFLE, sort=False)
    off.run(steps=20)
    assert off.engine_order is None and off.engine_choice.compiled.order.identity
    on = pile(SHUFFLE)
    on.run(steps=20)
    assert np.array_equal(on.engine_order, sorted_order(pile(SHUFFLE).state, on.engine_choice.compiled.sort_cell(on)).body)
    on.add_grains(Disk(1.0), [[10.0, 25.0]])
    assert on.engine_order is None                                       # a new set of bodies: sorted again
    on.run(steps=5)
    assert on.engine_order.shape == (N + 1,) and on.state.q.shape == (3, N + 1)

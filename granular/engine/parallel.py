r"""Multi-threaded Numba kernels of the compiled engine (``Simulation(threads=N)``, N > 1).

``threads=1`` (the default) runs the serial kernels of :mod:`granular.engine.kernels` and never
loads this module. With ``threads > 1`` the compiled engine runs the threaded driver of its loop
(:func:`granular.engine.loop.threaded_run_steps`), built on the kernels here, instead: the same
steps, the same arithmetic, spread over Numba's thread pool (``numba.prange``), and **bit-identical
to the serial kernels for every thread count**. That is by construction, not by luck.

The contact loop: chunks of rows, destination rows and the seam
---------------------------------------------------------------
The serial loop (:func:`granular.engine.loop.forces`) zeroes ``F`` and visits the candidate rows
in ascending order (site by site; a site's partners as the neighbour build sorted them: sites,
wall spheres, flat walls). Each touching row adds its force and torque into body *i* (``F += f``,
``T += a_i x f + tau``), then, if the partner is a site, the negatives into body *j*. Floating-point
addition is not associative, so what fixes a body's bits is the sequence of numbers added into it:
its rows, in ascending row order, starting from 0.0. Reproduce that sequence and the bits follow,
whichever thread does the adding.

The bodies are kept in space order (:mod:`granular.engine.order`), so the rows of consecutive
sites are neighbours in space. At every neighbour build :func:`seam_tables` cuts the sites into
one contiguous chunk per thread, balanced by work (a touching row costs :data:`TOUCH_COST`, one
that does not 1; a site's wall rows go with it). A body's *owner* is the chunk of its first site;
a **seam body** is a body that a row of another chunk touches, as site *i* or, through ``sb``, as
partner *j*: in a pile cut in two, the few bodies along the cut. Every other body is touched by its
owner's rows only. Each side of each row gets a *destination*, a row of the force buffer ``FX``
(:func:`force_scratch`): the body's own row ``FX[b]`` for a non-seam body, and for a seam body a
*slot*, a buffer row of its own after the bodies' rows (``DI``, ``DJ``). Then :func:`granular.engine.loop.threaded_forces`:

1. ``prange`` over the chunks: each chunk zeroes the non-seam bodies it owns and its slots, and
   runs the serial loop over its own rows in ascending order (the same compiled function,
   :func:`granular.engine.loop._rows`, given the chunk's range of sites and the destinations),
   each row side adding into its destination with the serial loop's expressions. A non-seam body's
   row is added into by its owner alone, in ascending row order onto 0.0: the serial sequence. A
   slot is added into once, onto 0.0;
2. each seam body sums its slots in ascending row order from 0.0 (the CSR ``sstart, SL``). An *i*
   side's slot holds ``0.0 + f = f``, a *j* side's ``0.0 - f = -f``, and ``s + (-f)`` equals
   ``s - f`` exactly in IEEE arithmetic; a row that does not touch leaves its slot at 0.0, and
   adding 0.0 changes no sum that starts from 0.0 (such a sum is never -0.0): again the serial
   sequence, bit for bit.

The loop tests no per-row flags: a site's byte ``SF`` says which of its rows' sides have
destinations, and a row's destinations are one or two more loads from the tables, only for the
sites that have a seam row (on the 16 000-disk settled pile of
``benchmarks/threads_compare.py`` cut in two, 1 082 of 16 000 sites and 501 seam bodies). Those
sites form one band around the cut (``band`` of :func:`seam_tables`), and outside it a chunk runs
the serial loop's own compiled specialisation, with no destinations at all; a chunk zeroes its
bodies as one run of the buffer. An earlier
version flagged each row and kept a seam row's force and branch vectors in a table for a serial seam
pass that formed the torques again, with the serial loop's expressions so that LLVM contracted them
the same way. Destination rows removed that pass and its copy of the torque expressions; they did
not remove the cost of the threaded loop itself: on one chunk and one thread it still ran 10-12 %
over the serial loop (865-900 against 780-820 us at 16 000 disks, quiet moments of session 9), as
the flagged version did (915 against 820 us). The band alone changed little (6-12 % over); zeroing
a chunk's bodies as one run brought it to 6 % (981 against 928 us, minimum of 60 batches of 20
calls on a busy machine, session 10). What remains is the parallel region and the row loop's
register pressure: its assembly holds more array descriptors live than there are registers and
spills them to the stack.

The seam is short (the cut's length, not the pile's area), so the serial part is small and the
threads do one serial loop's work between them.

Contact counts (an integer sum) and the largest overlap (a maximum) are per chunk, order-free. The
contact memory ``Hn`` is per row, so each row writes its own. With the energy ledger on, the contact
buffer ``cb`` is indexed by *row* (``cbi[row] = -1`` for a row that does not touch) and
:func:`granular.engine.kernels.powers` skips those rows: it sums the contacts in the serial order.

The rest of a step
------------------
Everything else is element-wise (site positions, the integrator's kicks and drifts, Gear's predictor
and corrector) or a maximum (the skin check), which does not depend on the order; the sums that remain
(the ledger's powers and kinetic energy) run serially, in the serial order. A velocity-Verlet step has
four parallel regions (each costs a synchronisation, and on a shared machine a wait for a thread that
lost its core): :func:`kick_drift_all` (half kick and drift), :func:`place_all_sites` (site positions and
the skin check), :func:`granular.engine.loop.threaded_forces`, and :func:`accelerate_all` (accelerations and the second half kick).
Between two steps that nothing looks at (no ledger sum, no divergence check, not the end of a run:
most steps with the ledger off) the driver does one step's accelerations and second half kick and the
next step's half kick, drift and site positions in a single region (:func:`close_and_open`), so
such a step has two regions: that one and :func:`granular.engine.loop.threaded_forces`. The streaming kernels run the serial ones
(:func:`granular.engine.kernels._accelerate`, ``kick_drift``, ``place_sites``) on blocks of
:data:`_BLOCK` bodies or sites, passed as array views that start at 0: LLVM vectorises those loops,
where a loop whose index starts at a variable keeps Numba's negative-index wraparound and does not
vectorise (at 16 000 disks on one thread the fused step boundary took 150 us written that way, 115 us
body by body, and 78 us in views; on two threads 45 us).

The neighbour build
-------------------
The neighbour build runs on the threads too, and matters where grains move (the pour of
``benchmarks/threads_compare.py`` rebuilds the list every ~50 steps; a settled pile less than once per
1 000): :func:`build_lists` gives the serial build's lists, capacity and carried memory, element for
element. Its cell grid of the sites is binned on the threads (:func:`granular.engine.grid.site_grid`: a
counting sort in which each thread owns a run of cells, with serial sums of the runs' totals; the serial
grid's arrays, whatever the number of parts); the sites are then searched by chunks in parallel and
copied into the CSR list in parallel. :func:`seam_tables` follows with three parallel regions (the row
costs of blocks of sites, whose running sums give the cuts; each chunk's marks of the bodies it touches
and does not own; each chunk's destinations and slots, numbered from its own first slot) and serial
passes over counts only (the blocks' and chunks' totals, the seam bodies, and the seam's slots in the
bands, which are short): the tables of the serial version it replaced, array for array
(``tests/test_threaded_grid.py`` keeps that version as its oracle), but for ``bcut``, the streaming
kernels' share of the bodies, which is now equal work (bodies plus sites) rather than the contact loop's
cut: late in the pour a quarter of the sites holds half the contact work, and the cut gave one thread
three quarters of the bodies to move (element-wise kernels: the same bits on any share).

The threaded build is the serial build's algorithm with its loops cut into chunks, and it calls the
serial pieces rather than copies of them: the site search (:func:`granular.engine.kernels.site_candidates`,
one site's sorted partners into a scratch array), the CSR start and capacity
(:func:`granular.engine.kernels.list_start`) and the copy with the carried memory
(:func:`granular.engine.kernels.carry_rows`); only the grid of the sites
(:func:`granular.engine.grid.site_grid`, the serial grid's arrays) and the chunks' parts of the scratch
(:func:`_scratch_parts`) are its own. :func:`seam_tables` is one helper per table (:func:`_chunk_cuts`,
:func:`_owners`, :func:`_seam_bodies`, :func:`_destinations`, :func:`_seam_slots`, :func:`_owned_bodies`,
:func:`_body_cuts`). ``benchmarks/threads_phases.py`` times each phase of a step (grid, build, seam
tables, force pass, integration) on 1 and 2 threads, and both builds on one thread.

So a run with ``threads=2`` equals the same run with ``threads=1`` (and ``threads=8``) to the last
bit, checkpoints move between thread counts bit-identically, and the tests check it
(``tests/test_threads.py``). The chunks run the serial loop's own code with the same floating-point
liberties (:data:`granular.engine.kernels._FAST`: fused multiply-adds, no reassociation); only the
index a sum goes into differs, so LLVM contracts the arithmetic the same way; the tests would catch
a compiler that did not. The accelerations are compiled without those liberties, as in the serial
driver, and in a parallel region of their own (see :func:`accelerate_all`).

The arrays are those of :mod:`granular.engine.kernels` plus the seam tables (:func:`seam_tables`) and
the force pass's scratch (:func:`force_scratch`).
"""

from __future__ import annotations

import os

#: OpenMP workers (Numba's ``omp`` threading layer) that wait for the next parallel region spin this
#: many times before they sleep. libgomp's default (300 000) is fast on an idle machine but, on a
#: machine shared with other jobs, a spinning worker takes the core from the thread it waits for:
#: measured 1.7 ms per empty region with 2 threads on 2 busy cores, 0.09 ms with 2000. Set before
#: libgomp loads (the first parallel region of the process); a value already in the environment wins.
GOMP_SPINCOUNT_DEFAULT = "2000"


def configure_openmp() -> str:
    """Set ``GOMP_SPINCOUNT`` to :data:`GOMP_SPINCOUNT_DEFAULT` unless the environment has it; returns the value.

    Importing this module changes nothing in the process: the compiled engine calls this just before
    the first run with ``threads > 1`` starts Numba's thread pool (libgomp reads the variable when
    it loads, so a later change has no effect). A value you set yourself is kept.

    >>> import os
    >>> configure_openmp() == os.environ["GOMP_SPINCOUNT"]
    True
    """
    return os.environ.setdefault("GOMP_SPINCOUNT", GOMP_SPINCOUNT_DEFAULT)


import numpy as np
from numba import njit, prange

from . import kernels as _serial
from .grid import box_axes, site_grid
from .kernels import _accelerate as _accelerate_serial
from .kernels import (_closest, carry_rows, first_capacity, kick_drift, list_start, min_image, place_sites,
                      site_candidates, wrap_bodies)
from .numba_cache import key_caches

__all__ = ["build_lists", "configure_openmp", "force_scratch", "seam_tables"]

#: chunks of the order-free reductions (the largest displacement): a fixed number, whatever the threads
_CHUNKS = 64
#: bodies per block of :func:`close_and_open` (its arrays' share of a block, about 50 kB, stays in the core's cache)
_BLOCK = 512
#: the cost of a candidate row that touches, against 1 for one that does not (:func:`seam_tables` balances
#: the chunks with it): the ratio of the two rows' times in the contact loop, fitted on the settling
#: 64 000-disk pile of ``benchmarks/threads_compare.py`` (``benchmarks/chunk_costs.py``: least squares
#: over 32 ranges of sites, 2026-12-24: 12.4 ns a touching row, 2.1-2.3 ns one that does not, 4.3-6.2 ns
#: a site, so 5.4-5.9 and 1.9-2.7 in these units). With these weights the two chunks' loops take
#: 110 / 116 us (16 000 disks) and 481 / 456 us (64 000) on the settling pile, 813 / 839 us (64 000)
#: and 3 270 / 3 453 us (256 000) on the settled one (``results/chunk_costs*.json``)
TOUCH_COST = 7
#: the cost of a site itself (its loop over its rows, its body's zeroing), in the same units
SITE_COST = 2


@njit(cache=True, parallel=True)
def build_lists(x, rad, sb, fixed, any_fixed, skin, E, er, fA, fE, old_start, old_j, old_h, box=None, parts=2):
    """The neighbour list of :func:`granular.engine.kernels.build_lists`, searched on Numba's threads: the same
    ``(start, J, H)``, element for element (the capacity of ``J`` and ``H`` too; with a periodic ``box``
    the same grid of whole cells across the box and the same minimum images).

    The serial build's pieces, on threads: the sites are cut into a fixed number of chunks
    (:data:`_CHUNKS`, :func:`_scratch_parts`); each chunk's sites are searched in parallel
    (:func:`granular.engine.kernels.site_candidates`, the serial search) into the chunk's part of a scratch
    array (sized from the old list: twice its rows plus 16 per site). Then the CSR ``start`` and the capacity
    (:func:`granular.engine.kernels.list_start`, the serial rule), and the chunks copy their candidates and
    carry the contact memory (:func:`granular.engine.kernels.carry_rows`) in parallel. A chunk that overflows
    its part (a sudden crowd of candidates) makes the whole build fall back to the serial one, which
    gives the same lists. The sites' cell grid is binned on ``parts`` threads
    (:func:`granular.engine.grid.site_grid`, the serial grid's arrays for any ``parts``; the threaded
    driver passes its thread count), the wall spheres' grid serially (a wall has few).
    """
    ns = x.shape[0]
    rmax = _serial.largest(rad)
    g = site_grid(x, 2.0 * rmax + skin, box, parts)
    eg = _serial.wall_cells(E, rmax + _serial.largest(er) + skin)
    gf, gstart, gitems = g[:6], g[6], g[7]              # (frames and arrays apart: no tuple reads in the loop)
    ef, estart, eitems = eg[:6], eg[6], eg[7]
    nch = _CHUNKS
    size = (ns + nch - 1) // nch
    off = _scratch_parts(old_start, ns, nch, size)
    T = np.empty(off[nch], np.int32)
    m = np.zeros(ns, np.int64)
    fail = np.zeros(nch, np.int64)
    for c in prange(nch):
        pos = off[c]
        axes = box_axes(box)                          # (inlined: constants without a box, branches folded)
        for i in range(min(c * size, ns), min((c + 1) * size, ns)):
            p0 = pos
            pos = site_candidates(i, x, rad, sb, fixed, any_fixed, skin, gf, gstart, gitems, ef, estart, eitems, E, er,
                                  fA, fE, box, axes, None, T, p0, off[c + 1])
            if pos > off[c + 1]:
                fail[c] = 1
                break
            m[i] = pos - p0
    for c in range(nch):
        if fail[c] != 0:
            return _serial.build_lists(x, rad, sb, fixed, any_fixed, skin, E, er, fA, fE, old_start, old_j, old_h, box)
    start, cap = list_start(m, first_capacity(old_start, old_j, ns))
    out_j = np.empty(cap, np.int32)
    out_h = np.zeros((old_h.shape[0], cap))
    for c in prange(nch):
        carry_rows(min(c * size, ns), min((c + 1) * size, ns), T, off[c], start, out_j, out_h, old_start, old_j, old_h)
    return start, out_j, out_h


@njit(cache=True)
def _scratch_parts(old_start, ns, nch, size):
    """Where each chunk of ``size`` sites writes its candidates in the threaded build's scratch: ``off`` (nch + 1,), chunk
    ``c`` owning ``off[c] <= r < off[c + 1]``, twice the old list's rows of its sites plus 16 per site plus 64 (the
    old rows counted only if ``old_start`` covers the ``ns`` sites)."""
    have_old = old_start.shape[0] == ns + 1
    off = np.zeros(nch + 1, np.int64)
    for c in range(nch):
        lo = min(c * size, ns)
        hi = min((c + 1) * size, ns)
        old = old_start[hi] - old_start[lo] if have_old else 0
        off[c + 1] = off[c] + 2 * old + 16 * (hi - lo) + 64
    return off


@njit(cache=True)
def seam_tables(start, J, sb, nb, nch, x, rad, E, er, fA, fE, box=None):
    r"""The chunks of the force pass and their seam, for ``nch`` chunks of the candidate list ``(start, J)``.

    ``x, rad`` are the site centres and radii now, ``E, er, fA, fE`` the walls' spheres and segments
    (:func:`granular.engine.loop.forces`; for the balance only: any positions give correct tables; a
    periodic ``box`` of :func:`granular.engine.kernels.box_array` makes a site pair's separation its
    minimum image, as in the contact loop). Computed on Numba's threads, the same arrays as serially for any
    thread count (see "The neighbour build" above). Returns
    ``(cut, bcut, SF, DI, DJ, zbase, ostart, OB, sstart, SB, SL, band)``:

    * ``cut`` (nch + 1,): chunk ``c`` is the sites ``cut[c] <= i < cut[c + 1]`` with all their rows
      (site pairs and walls); the cuts balance the work, a row costing :data:`TOUCH_COST` where it
      touches now and 1 where it does not (a touching row runs the law and the scatter);
    * ``bcut`` (nch + 1,): the streaming kernels' share of the bodies (:func:`close_and_open` and the
      others), chunk ``c`` moving the bodies ``bcut[c] <= b < bcut[c + 1]``: equal shares of bodies plus
      sites for sites grouped by body (as the engine's order keeps them), else of bodies. Not the
      contact loop's cut: where the contacts crowd into part of the scene (the pour's landed bottom,
      a quarter of the sites holding half the contact work late in the 16 000-disk pour) the cut by
      contact work would give one thread three quarters of the bodies to move. An element-wise kernel
      gives the same bits on any share;
    * a body's *owner* is the chunk of its first site; a **seam body** is one that a row of another
      chunk touches (as its site *i* or, through ``sb``, as its partner *j*). Every other body is
      touched by its owner's rows only;
    * ``SF`` (n_sites,) int8: bit 0 set where site *i*'s body is a seam body, bit 1 where a partner
      of one of its rows is (the contact loop reads the destinations of those sites' rows only);
    * ``DI, DJ`` (capacity,) int64: each row's *destinations*, the rows of the force buffer that its
      *i* and *j* sides are added into (see :func:`granular.engine.loop._rows`): the body's own
      row for a non-seam body; for a seam body, a *slot*: a buffer row of that one row side alone,
      numbered from ``nb`` on in ascending row order (*i* side before *j* side). ``DJ`` of a wall row
      is 0 and unused;
    * ``zbase`` (nch + 1,): chunk ``c``'s rows own the slots ``zbase[c] <= d < zbase[c + 1]`` (it
      zeroes them before its rows); the force buffer has ``zbase[nch]`` rows
      (:func:`force_scratch`);
    * ``ostart, OB``: the non-seam bodies by owner (bodies with no site go with chunk 0), CSR;
      the force pass zeroes them in their owner's chunk. Empty (``ostart`` all 0) when the sites are
      grouped by body: then ``band`` gives each chunk's bodies as one run;
    * ``sstart, SB, SL``: the seam bodies ``SB`` and, for each, its slots in ascending row order
      (``SL``, buffer rows);
    * ``band`` (nch, 4) int64: ``band[c, 0:2]`` the smallest run of chunk ``c``'s sites that holds
      every site with ``SF != 0`` (empty, ``cut[c], cut[c]``, if none): outside it the chunk's rows
      all add into their own bodies' rows, and the force pass runs the serial loop there, without
      destinations; ``band[c, 2:4]`` the run of bodies the chunk zeroes, those whose first site it
      holds, when the sites are grouped by body (the seam bodies among them are overwritten by the seam
      sums), else ``0, 0``. In a pile cut in two the seam sites form one band around the cut
      (sites 7003-8005 of the 16 000-disk pile of ``benchmarks/threads_compare.py``).
    """
    bstart, grouped = body_sites(sb, nb)
    cut = _chunk_cuts(start, J, x, rad, E, er, fA, fE, sb.shape[0], nch, box)
    owner = _owners(cut, sb, nb, grouped)
    seam, sidx, SB = _seam_bodies(start, J, sb, nb, cut, grouped, bstart, owner)
    DI, DJ, SF, band, zbase = _destinations(start, J, sb, nb, cut, seam)
    counts, SL = _seam_slots(start, J, sb, nb, seam, sidx, SB.shape[0], band, zbase, DI, DJ)
    ostart, OB = _owned_bodies(seam, owner, nch, grouped)
    bcut = _body_cuts(bstart, grouped, nb, sb.shape[0], cut, band)
    return cut, bcut, SF, DI, DJ, zbase, ostart, OB, counts, SB, SL, band


@njit(cache=True, parallel=True)
def _chunk_cuts(start, J, x, rad, E, er, fA, fE, ns, nch, box):
    """The chunks' cuts ``cut`` (nch + 1,): chunk ``c`` is the sites ``cut[c] <= i < cut[c + 1]``, balanced by work.

    A site's work is :func:`_site_work` (``ns`` sites). The sites are cut into :data:`_CHUNKS` blocks (fewer if there are fewer
    sites): each block's running sum ``Wl`` in parallel, the blocks' totals ``btot`` summed serially; then
    ``cut[c]`` is the first site whose work before it reaches ``c / nch`` of the total (:func:`_first_at_least`).
    Integer sums: the same cuts for any thread count.
    """
    ne = E.shape[0]
    px, py, Lx, Ly = box_axes(box)
    nblk = min(_CHUNKS, max(ns, 1))
    bs = (ns + nblk - 1) // nblk
    Wl = np.empty(ns + 1, np.int64)                   # Wl[i + 1]: the work of site i's block up to site i
    btot = np.zeros(nblk + 1, np.int64)
    for blk in prange(nblk):
        run = 0
        for i in range(min(blk * bs, ns), min((blk + 1) * bs, ns)):
            run += _site_work(i, start, J, x, rad, E, er, fA, fE, ns, ne, px, py, Lx, Ly, box)
            Wl[i + 1] = run
        btot[blk + 1] = run
    for blk in range(nblk):
        btot[blk + 1] += btot[blk]
    total = btot[nblk]
    cut = np.empty(nch + 1, np.int64)               # the first site i with W[i] >= the chunk's share of the work,
    cut[0] = 0                                      # W[i] the work before site i (btot[blk] + Wl[i] in its block)
    for c in range(1, nch):
        cut[c] = _first_at_least(Wl, btot, bs, ns, (total * c) // nch)
    cut[nch] = ns
    return cut


@njit(cache=True)
def _owners(cut, sb, nb, grouped):
    """Each body's owner, the chunk of its first site (``owner`` (nb,), -1 for a body without sites); empty when the
    sites are ``grouped`` by body (then chunk ``c`` owns the bodies whose first site it holds, :func:`_owns`)."""
    nch = cut.shape[0] - 1
    owner = np.full(0 if grouped else nb, -1, np.int64)
    if not grouped:
        for c in range(nch):
            for s in range(cut[c], cut[c + 1]):
                if owner[sb[s]] < 0:
                    owner[sb[s]] = c
    return owner


@njit(cache=True, parallel=True)
def _seam_bodies(start, J, sb, nb, cut, grouped, bstart, owner):
    """The seam bodies: those that a row of a chunk other than their owner's touches (as site *i* or partner *j*).

    Each chunk marks, in its own row of marks and in parallel, the bodies its rows touch that it does not own;
    then serially ``seam`` (nb,) bool is any chunk's mark, ``sidx`` (nb,) a seam body's number (-1 for the
    others, in ascending body order) and ``SB`` (n_seam,) the seam bodies. Returns ``(seam, sidx, SB)``.
    """
    nch = cut.shape[0] - 1
    ns = sb.shape[0]
    mark = np.zeros((nch, nb), np.bool_)
    for c in prange(nch):
        for i in range(cut[c], cut[c + 1]):
            if start[i + 1] > start[i] and not _owns(c, sb[i], grouped, bstart, cut, owner):
                mark[c, sb[i]] = True
            for row in range(start[i], start[i + 1]):
                j = J[row]
                if j < ns and not _owns(c, sb[j], grouped, bstart, cut, owner):
                    mark[c, sb[j]] = True
    seam = np.zeros(nb, np.bool_)
    sidx = np.full(nb, -1, np.int64)
    nseam = 0
    for b in range(nb):
        m = False
        for c in range(nch):
            m = m or mark[c, b]
        seam[b] = m
        if m:
            sidx[b] = nseam
            nseam += 1
    SB = np.empty(nseam, np.int64)
    for b in range(nb):
        if seam[b]:
            SB[sidx[b]] = b
    return seam, sidx, SB


@njit(cache=True, parallel=True)
def _destinations(start, J, sb, nb, cut, seam):
    """Each row's destinations ``DI, DJ`` (capacity,), the sites' flags ``SF``, the chunks' ``band`` and slot bases ``zbase``.

    In parallel, chunk by chunk, rows in ascending order: a side whose body is not a seam body adds into that
    body's row (``DI[row] = b``); a seam body's side gets the chunk's next slot, numbered from ``nb`` (the *i*
    side before the *j* side; a wall row's ``DJ`` is 0). ``SF[i]`` has bit 0 where site *i*'s body is a seam
    body and bit 1 where a partner of its rows is; ``band[c, 0:2]`` the run of the chunk's sites with ``SF != 0``
    (``cut[c], cut[c]`` for none; ``band[c, 2:4]`` is filled by :func:`_body_cuts`). Then serially
    ``zbase`` (nch + 1,): chunk ``c``'s slots start at ``zbase[c]`` (``nb`` plus the slots of the chunks before);
    the slots in ``DI, DJ`` are still numbered from ``nb`` in each chunk (:func:`_seam_slots` moves them up).
    """
    nch = cut.shape[0] - 1
    ns = sb.shape[0]
    cap = J.shape[0]
    DI = np.empty(cap, np.int64)
    DJ = np.empty(cap, np.int64)
    DJ[start[ns]:] = 0                                # (the spare capacity: unused)
    SF = np.zeros(ns, np.int8)
    band = np.zeros((nch, 4), np.int64)
    nslot = np.zeros(nch, np.int64)
    for c in prange(nch):
        slot = nb
        lo = cut[c + 1]
        hi = cut[c]
        for i in range(cut[c], cut[c + 1]):
            bi = sb[i]
            f = 0
            for row in range(start[i], start[i + 1]):
                if seam[bi]:
                    DI[row] = slot
                    slot += 1
                    f |= 1
                else:
                    DI[row] = bi
                j = J[row]
                DJ[row] = 0
                if j < ns:
                    bj = sb[j]
                    if seam[bj]:
                        DJ[row] = slot
                        slot += 1
                        f |= 2
                    else:
                        DJ[row] = bj
            SF[i] = f
            if f != 0:
                lo = min(lo, i)
                hi = i + 1
        if hi <= lo:
            lo = cut[c]
            hi = cut[c]
        band[c, 0] = lo
        band[c, 1] = hi
        nslot[c] = slot - nb
    zbase = np.empty(nch + 1, np.int64)               # chunk c's slots start at zbase[c] (the chunks before it)
    zbase[0] = nb
    for c in range(nch):
        zbase[c + 1] = zbase[c] + nslot[c]
    return DI, DJ, SF, band, zbase


@njit(cache=True)
def _seam_slots(start, J, sb, nb, seam, sidx, nseam, band, zbase, DI, DJ):
    """The seam's slots, serially over the chunks' bands only (a site outside its band has no seam side).

    Each slot in ``DI, DJ`` is moved up by its chunk's ``zbase[c] - nb`` (in place); each seam body's slots are
    counted, then listed in ascending row order: the CSR ``(sstart, SL)``, ``sstart`` (n_seam + 1,) and ``SL``
    the buffer rows. Returns ``(sstart, SL)``.
    """
    nch = band.shape[0]
    ns = sb.shape[0]
    counts = np.zeros(nseam + 1, np.int64)
    for c in range(nch):
        shift = zbase[c] - nb
        for i in range(band[c, 0], band[c, 1]):
            bi = sb[i]
            for row in range(start[i], start[i + 1]):
                if seam[bi]:
                    DI[row] += shift
                    counts[sidx[bi] + 1] += 1
                j = J[row]
                if j < ns and seam[sb[j]]:
                    DJ[row] += shift
                    counts[sidx[sb[j]] + 1] += 1
    for e in range(nseam):
        counts[e + 1] += counts[e]
    fill = counts[:-1].copy()
    SL = np.empty(counts[nseam], np.int64)
    for c in range(nch):
        for i in range(band[c, 0], band[c, 1]):
            bi = sb[i]
            for row in range(start[i], start[i + 1]):
                if seam[bi]:
                    SL[fill[sidx[bi]]] = DI[row]
                    fill[sidx[bi]] += 1
                j = J[row]
                if j < ns and seam[sb[j]]:
                    SL[fill[sidx[sb[j]]]] = DJ[row]
                    fill[sidx[sb[j]]] += 1
    return counts, SL


@njit(cache=True)
def _owned_bodies(seam, owner, nch, grouped):
    """The non-seam bodies by owner, CSR ``(ostart, OB)`` (bodies without sites go with chunk 0): the bodies each chunk
    zeroes. Empty (``ostart`` all 0) when the sites are ``grouped`` by body: ``band[c, 2:4]`` is then a run."""
    nb = seam.shape[0]
    ostart = np.zeros(nch + 1, np.int64)
    OB = np.empty(0, np.int64)
    if not grouped:
        for b in range(nb):
            if not seam[b]:
                ostart[max(owner[b], 0) + 1] += 1
        for c in range(nch):
            ostart[c + 1] += ostart[c]
        ofill = ostart[:-1].copy()
        OB = np.empty(ostart[nch], np.int64)
        for b in range(nb):
            if not seam[b]:
                c = max(owner[b], 0)
                OB[ofill[c]] = b
                ofill[c] += 1
    return ostart, OB


@njit(cache=True)
def _body_cuts(bstart, grouped, nb, ns, cut, band):
    """The streaming kernels' shares of the bodies, ``bcut`` (nch + 1,): equal work (bodies plus sites) for sites grouped
    by body (:func:`_first_body_at_least`), else equal numbers of bodies. For grouped sites it also writes
    ``band[c, 2:4]``, the run of bodies chunk ``c`` owns and zeroes (those whose first site it holds)."""
    nch = cut.shape[0] - 1
    bcut = np.empty(nch + 1, np.int64)
    for c in range(nch + 1):
        if grouped:                                   # (a body and its sites: the first b with b + bstart[b] >= the share)
            bcut[c] = _first_body_at_least(bstart, nb, ((nb + ns) * c) // nch)
        else:
            bcut[c] = (nb * c) // nch
    bcut[nch] = nb
    if grouped:
        for c in range(nch + 1):
            own = np.searchsorted(bstart[:nb], cut[c]) if c < nch else nb
            if c < nch:
                band[c, 2] = own
            if c > 0:
                band[c - 1, 3] = own
    return bcut


@njit(cache=True)
def _first_body_at_least(bstart, nb, target):
    """The first body ``b`` (at most ``nb``) with ``b + bstart[b] >= target`` (bodies plus sites before it; increasing in
    ``b``): a binary search."""
    lo = 0
    hi = nb
    while lo < hi:
        mid = (lo + hi) // 2
        if mid + bstart[mid] >= target:
            hi = mid
        else:
            lo = mid + 1
    return lo


@njit(cache=True, inline="always")
def _owns(c, b, grouped, bstart, cut, owner):
    """Whether chunk ``c`` owns body ``b`` (holds its first site): ``cut[c] <= bstart[b] < cut[c + 1]`` for sites grouped
    by body, else ``owner[b] == c``."""
    if grouped:
        return cut[c] <= bstart[b] < cut[c + 1]
    return owner[b] == c


@njit(cache=True)
def _first_at_least(Wl, btot, bs, ns, target):
    """The first site ``i`` (at most ``ns``) whose work before it, ``W[i]``, is at least ``target``: ``W[i]`` is
    ``btot[k] + Wl[i]`` for site ``i`` inside block ``k = i // bs`` (``Wl[i]`` the block's running sum up to site
    ``i - 1``, 0 at the block's first site). Binary search over the blocks, then inside one (``W`` is nondecreasing)."""
    nblk = btot.shape[0] - 1
    k = 0
    while k < nblk and btot[k + 1] < target:          # the block where W reaches the target (a few blocks)
        k += 1
    lo = min(k * bs, ns)
    hi = min((k + 1) * bs, ns)
    for i in range(lo, hi):
        w = btot[k] + (Wl[i] if i > lo else 0)
        if w >= target:
            return i
    return min(ns, hi)


@njit(cache=True, inline="always")
def _site_work(i, start, J, x, rad, E, er, fA, fE, ns, ne, px, py, Lx, Ly, box):
    """Site ``i``'s weight in the chunks' balance: :data:`SITE_COST` plus, per row, :data:`TOUCH_COST` if it touches
    now (minimum-image separations of site pairs in a periodic ``box``), else 1."""
    w = SITE_COST
    for row in range(start[i], start[i + 1]):
        j = J[row]
        if j < ns:
            pjx, pjy, rj = x[j, 0], x[j, 1], rad[j]
        elif j < ns + ne:
            pjx, pjy, rj = E[j - ns, 0], E[j - ns, 1], er[j - ns]
        else:
            f = j - ns - ne
            pjx, pjy = _closest(x[i, 0], x[i, 1], fA[f, 0], fA[f, 1], fE[f, 0], fE[f, 1])
            rj = 0.0
        dx = pjx - x[i, 0]
        dy = pjy - x[i, 1]
        if box is not None:
            if j < ns:
                dx = min_image(dx, Lx, px)
                dy = min_image(dy, Ly, py)
        rs = rad[i] + rj
        w += TOUCH_COST if dx * dx + dy * dy < rs * rs else 1
    return w


@njit(cache=True)
def force_scratch(tables):
    """The force pass's buffers for ``tables`` (:func:`seam_tables`): ``(FX, cnt, wst)``.

    ``FX`` (``zbase[nch]``, 3) the force buffer: the bodies' forces and torques in its first
    ``n_bodies`` rows (``FX[:n_bodies]`` is the ``F`` of the serial kernels), the seam's slots after
    them; ``cnt`` and ``wst`` (chunks,) each chunk's contacts and largest relative overlap.
    """
    zbase = tables[5]
    nch = zbase.shape[0] - 1
    return np.zeros((zbase[nch], 3)), np.zeros(nch, np.int64), np.zeros(nch)


@njit(cache=True, parallel=True)
def accelerate_all(F, inv, grav, a, v, h, kick, bcut):
    """Every body's acceleration ``a = F / m + g`` (``inv`` holds 1/m, 1/m, 1/I), then (``kick``) velocity Verlet's
    half kick ``v += a h``: the serial :func:`granular.engine.kernels._accelerate` on each chunk's bodies
    (``bcut``, :func:`seam_tables`) in parallel, so the same bits.

    A parallel region of its own: done inside :func:`granular.engine.loop.threaded_forces`'s region (each chunk its own bodies once its
    rows are done), the step changed in the last bits (measured: LLVM fused the multiply and the add
    there, under the contact loop's liberties, although this is compiled without them).
    """
    for c in prange(bcut.shape[0] - 1):
        b0 = bcut[c]
        b1 = bcut[c + 1]
        _accelerate_serial(F[b0:b1], inv[b0:b1], grav[b0:b1], a[b0:b1], v[b0:b1], h, kick)


@njit(cache=True, parallel=True)
def place_all_sites(q, sb, off, rigid, x, z0, cut, box=None):
    """World site centres into ``x`` and the largest squared displacement since the last build (``z0``): the serial
    :func:`granular.engine.kernels.place_sites` on each chunk's sites (``cut``) in parallel (a ``max``
    reduction: exact in any order; with a periodic ``box``, minimum-image displacements)."""
    worst = 0.0
    for c in prange(cut.shape[0] - 1):
        s0 = cut[c]
        s1 = cut[c + 1]
        worst = max(worst, place_sites(q, sb[s0:s1], off[s0:s1], rigid, x[s0:s1], z0[s0:s1], box))
    return worst


@njit(cache=True, parallel=True)
def wrap_all(q, box, bcut):
    """Body centres back into the periodic ``box``: the serial :func:`granular.engine.kernels.wrap_bodies` on each
    chunk's bodies (``bcut``) in parallel (element-wise: the same bits)."""
    for c in prange(bcut.shape[0] - 1):
        wrap_bodies(q[bcut[c]:bcut[c + 1]], box)


@njit(cache=True)
def body_sites(sb, nb):
    """``(bstart, grouped)``: body ``b``'s sites are ``bstart[b] <= s < bstart[b + 1]`` (nb + 1,), if ``grouped``: the
    sites are in body order, each body's together (what the engine's order gives; a body with no site has
    an empty range). Without that, ``bstart`` means nothing and the driver does not use it."""
    bstart = np.zeros(nb + 1, np.int64)
    grouped = True
    for s in range(sb.shape[0]):
        bstart[sb[s] + 1] += 1
        if s > 0 and sb[s] < sb[s - 1]:
            grouped = False
    for b in range(nb):
        bstart[b + 1] += bstart[b]
    return bstart, grouped


@njit(cache=True, parallel=True)
def close_and_open(F, inv, grav, a, v, q, af, vf, qf, h, dt, bstart, sb, off, rigid, x, z0, bcut, box=None):
    """Velocity Verlet across a step boundary in one parallel region: the last step's accelerations and
    second half kick (:func:`accelerate_all`), this step's half kick and drift (:func:`kick_drift_all`), and
    the site positions with the skin check (:func:`place_all_sites`). ``af, vf, qf`` are the flat
    (3 n_bodies,) views of ``a, v, q``; the sites are grouped by body, body ``b``'s being
    ``bstart[b] <= s < bstart[b + 1]`` (:func:`body_sites`).

    ``prange`` over the streaming kernels' shares of the bodies (``bcut`` of :func:`seam_tables`: equal shares
    of bodies and sites); each chunk, block by block
    of :data:`_BLOCK` bodies, runs the serial kernels (:func:`granular.engine.kernels._accelerate`,
    ``kick_drift``, ``place_sites``) one after the other on the block's bodies and their sites,
    while the block sits in the cache. The same operations on the same numbers in the same order as
    the three kernels one after the other (so the same bits), with one synchronisation instead of
    three. Each kernel gets its block as array views starting at 0: loops whose indices start at a
    variable keep Numba's negative-index wraparound and do not vectorise (measured on 16 000 bodies,
    one thread: 150 us against 78 us). The driver uses it when nothing needs the state between the
    two steps (no ledger sum, no divergence check, not the run's last step). Returns the largest
    squared site displacement since ``z0``. With a periodic ``box`` each block's bodies are wrapped
    (:func:`granular.engine.kernels.wrap_bodies`) between the drift and their sites' placement, as the
    serial driver wraps all bodies there.
    """
    worst = 0.0
    for c in prange(bcut.shape[0] - 1):
        m = 0.0
        for b0 in range(bcut[c], bcut[c + 1], _BLOCK):
            b1 = min(b0 + _BLOCK, bcut[c + 1])
            s0 = bstart[b0]
            s1 = bstart[b1]
            _accelerate_serial(F[b0:b1], inv[b0:b1], grav[b0:b1], a[b0:b1], v[b0:b1], h, True)
            kick_drift(af[3 * b0:3 * b1], vf[3 * b0:3 * b1], qf[3 * b0:3 * b1], h, dt)
            if box is not None:
                wrap_bodies(q[b0:b1], box)
            m = max(m, place_sites(q, sb[s0:s1], off[s0:s1], rigid, x[s0:s1], z0[s0:s1], box))
        worst = max(worst, m)
    return worst


@njit(cache=True, parallel=True)
def kick_drift_all(qf, vf, af, h, dt, bcut):
    """``v += a h`` then ``q += v dt`` on the flat (3 n_bodies,) views: the serial
    :func:`granular.engine.kernels.kick_drift` on each chunk's bodies (``bcut``) in parallel."""
    for c in prange(bcut.shape[0] - 1):
        d0 = 3 * bcut[c]
        d1 = 3 * bcut[c + 1]
        kick_drift(af[d0:d1], vf[d0:d1], qf[d0:d1], h, dt)


@njit(cache=True, parallel=True)
def euler_all(qf, vf, af, dt):
    """Explicit Euler on the flat views: ``q += v dt`` with the old ``v``, then ``v += a dt``."""
    for d in prange(qf.shape[0]):
        dq = vf[d] * dt
        vf[d] += af[d] * dt
        qf[d] += dq


@njit(cache=True, parallel=True)
def gear_predict(R, RP, binom, qf, vf, dt):
    nk = R.shape[0]
    nd = R.shape[1]
    for d in prange(nd):
        for jj in range(nk):
            acc = binom[jj, jj] * R[jj, d]
            for kk in range(jj + 1, nk):
                acc += binom[jj, kk] * R[kk, d]
            RP[jj, d] = acc
        qf[d] = RP[0, d]
        vf[d] = RP[1, d] / dt


@njit(cache=True, parallel=True)
def gear_correct(RP, gc, af, c2, qf, vf, dt):
    nk = RP.shape[0]
    nd = RP.shape[1]
    for d in prange(nd):
        delta = af[d] * c2 - RP[2, d]
        for kk in range(nk):
            RP[kk, d] += gc[kk] * delta
        qf[d] = RP[0, d]
        vf[d] = RP[1, d] / dt


#: the disk cache of this module's compiled functions, keyed by the sources of the modules they call too
#: (:mod:`granular.engine.numba_cache`: else an edit there would leave stale machine code here)
_CACHE_KEYS = key_caches(globals())

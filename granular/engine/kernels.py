r"""Numba kernels of the compiled engine that no law changes: neighbour build, walls, integrators, ledger.

Every function here is plain scalar code over the documented arrays of
:mod:`granular.engine.compiled`, compiled once by Numba (``cache=True``: the machine code is
kept in ``__pycache__`` and reused by later processes). The physics is the same as the
reference engine's, line by line:

* site centres :math:`\mathbf r_s = \mathbf X_b + R(\theta_b)\,\mathbf a_s`;
* a contact between site *i* and a partner *j* (another site, a sphere of a rough wall, or
  the closest point of a flat wall) when :math:`d = |\mathbf r_j - \mathbf r_i| < r_i + r_j`;
  normal :math:`\hat n = (\mathbf r_j - \mathbf r_i)/d`, overlap :math:`\delta = r_i + r_j - d`,
  contact point :math:`\mathbf p = \mathbf r_i + (r_i - \delta/2)\,\hat n`, branch vectors
  :math:`\mathbf a = \mathbf p - \mathbf X`, relative velocity at the contact point
  :math:`\mathbf v_{ij} = (\mathbf v_i + \omega_i\times\mathbf a_i) - (\mathbf v_j + \omega_j\times\mathbf a_j)`,
  :math:`v_n = \mathbf v_{ij}\cdot\hat n`, :math:`v_t = \mathbf v_{ij}\cdot\hat t`, :math:`\hat t = (-n_y, n_x)`;
* the law gives :math:`f_n, f_t`; the force on *i* is :math:`-f_n\hat n + f_t\hat t`, on *j* its
  negative, both at :math:`\mathbf p` (torques :math:`\mathbf a\times\mathbf F`).

The contact loop itself (``forces``, ``run_steps`` and their threaded twins) is not here: it
calls the laws of the scene, so :mod:`granular.engine.loop_builder` builds it for each set of laws from the
template :mod:`granular.engine.loop`, which calls the helpers of this module (everything here is the same
for every law, compiled once and cached once).

The integrators of :func:`granular.engine.loop.run_steps` (``method``): ``INTEG_VELOCITY_VERLET = 0``,
``INTEG_SYMPLECTIC_EULER = 1``, ``INTEG_EXPLICIT_EULER = 2`` and ``INTEG_GEAR = 3`` (Gear's
predictor-corrector of order ``K - 1`` on the scaled derivatives ``R`` (K, 3, n_bodies)), each the
same arithmetic as its class in :mod:`granular.integrators`.

Periodic boundaries (:class:`granular.boundaries.Periodic`) reach the kernels as one small array, the
*box* ``box = [lo_x, lo_y, L_x, L_y, periodic_x, periodic_y]`` (float64, (6,); :func:`box_array`), or
``None`` for a scene without them. Every kernel that takes it tests ``box is not None`` outside its
loops, so Numba compiles the two cases apart and the case without a box is the code it was before
(same machine code, same bits, same speed). With a box, along a periodic axis of length :math:`L`:

* a site-site separation is its minimum image :math:`\Delta x - L\,\mathrm{rint}(\Delta x / L)`
  (:func:`min_image`: the formula of :meth:`granular.boundaries.Periodic.minimum_image`, so the bits of
  the reference engine's), in the contact loop, the neighbour search and the skin check; walls are not
  periodic: a site meets a wall where the site is;
* body centres are wrapped back into the box before every evaluation of a step (:func:`wrap_bodies`,
  the formula of :meth:`granular.boundaries.Periodic.wrap`), and the sites placed from them: the wrap
  rule of :mod:`granular.engine.base` (for velocity Verlet and Gear right after the drift, for the
  Euler methods the drift of the step before);
* the cell grid of the neighbour search spans the box along that axis, with a whole number of cells
  (at least 3, else one cell across the box), and a site's neighbour cells are taken modulo the grid
  (:func:`build_lists`).

Lees-Edwards boxes (:class:`granular.boundaries.LeesEdwards`: periodic along x and y, the rows of images
above and below sliding along x) add a second small array, the *shear* ``shear = [phase, velocity_jump,
offset]`` (float64, (3,); :func:`shear_array`): :math:`\delta_0`, :math:`\dot\gamma L_y` and the offset
:math:`\delta(t) = (\delta_0 + \dot\gamma L_y t) \bmod L_x` of the current evaluation, which the driver
writes before every evaluation (:func:`shear_offset`, the float64 operations of
:meth:`LeesEdwards.offset <granular.boundaries.LeesEdwards.offset>` in a kernel compiled without fast-math, so
the same bits). ``shear`` is None for every other scene, and Numba compiles those kernels without it (the
code, bits and speed of before). With a shear, and ``box`` its box:

* a site-site separation is its sheared minimum image (:func:`sheared_image`: :math:`k_y = \mathrm{rint}(\Delta
  y/L_y)`, :math:`\Delta y - k_y L_y`, :math:`\Delta x - k_y\delta`, then the x minimum image; the formula of
  :meth:`LeesEdwards.image <granular.boundaries.LeesEdwards.image>`), in the contact loop, the neighbour search
  and the skin check, and the relative velocity of the pair gets :math:`-k_y\dot\gamma L_y` along x;
* body centres are wrapped with :func:`wrap_sheared` (:meth:`LeesEdwards.wrap_state
  <granular.boundaries.LeesEdwards.wrap_state>`: x velocities jump by :math:`-k\dot\gamma L_y`), and the jumps
  are counted per body for the ledger (:func:`jump_work`);
* the neighbour search bins the sites at their sheared-wrapped places and searches the row of cells across the
  y edge around the shifted place (:func:`build_lists`); the skin check adds the images' slide,
  :math:`3|\dot\gamma L_y|(t - t_{build})` (as the numpy engine does).

The neighbour list is one CSR table by site (``start`` of length ``n_sites + 1``, partners ``J``,
memory ``H`` of shape ``(k, capacity)``): a partner is another site ``j > i``, a rough-wall sphere
(``n_sites + element``) or a flat wall (``n_sites + n_elements + wall``), sorted (see
:func:`build_lists`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .grid import box_axes, serial_grid
from .numba_cache import key_caches
from .numba_uids import distinct_uids

distinct_uids()         # before anything compiles: ids that differ between processes (see granular.engine.numba_uids)

#: columns of the ledger's contact buffer ``cb``
N_RECORD = 12

INTEG_VELOCITY_VERLET = 0
INTEG_SYMPLECTIC_EULER = 1
INTEG_EXPLICIT_EULER = 2
INTEG_GEAR = 3

#: floating-point liberties of the contact loop: fused multiply-adds, reciprocals, signless zeros (results
#: change in the last bits, stay within 1e-12 of the reference engine, and stay deterministic); no
#: reassociation, and infinities (a wall's mass) keep their meaning
_FAST = {"contract", "arcp", "nsz"}

#: status codes returned by :func:`granular.engine.loop.run_steps`
DONE, NON_FINITE, OVERLAP, RUNAWAY = 0, 1, 2, 3


@njit(cache=True, inline="always")
def place_site(q, b, s, off, rigid, x):
    r"""Site ``s`` of body ``b`` into ``x[s]``: :math:`\mathbf r_s = \mathbf X_b + R(\theta_b)\,\mathbf a_s`
    (``off[s]`` is :math:`\mathbf a_s`; a body of one centred site, ``rigid`` False, has
    :math:`\mathbf r_s = \mathbf X_b`).

    The one copy of this arithmetic: :func:`site_positions` and the threaded
    :func:`granular.engine.parallel._place_site` inline it, so both give the same bits.
    """
    if rigid:
        c = math.cos(q[b, 2])
        sn = math.sin(q[b, 2])
        ox = off[s, 0]
        oy = off[s, 1]
        x[s, 0] = q[b, 0] + (c * ox - sn * oy)
        x[s, 1] = q[b, 1] + (sn * ox + c * oy)
    else:
        x[s, 0] = q[b, 0]
        x[s, 1] = q[b, 1]


@njit(cache=True)
def site_positions(q, sb, off, rigid, x):
    """World site centres into ``x`` (n_sites, 2) from body coordinates ``q`` (n_bodies, 3): :func:`place_site` for
    each site."""
    for s in range(sb.shape[0]):
        place_site(q, sb[s], s, off, rigid, x)


@njit(cache=True)
def checksum(words, seed):
    r"""A 64-bit checksum of the 64-bit ``words`` (1-D uint64: a float64 array's bytes, ``a.view(np.uint64)``).

    :math:`\sum_i \mathrm{mix}(w_i + K (i + 1) + s) \bmod 2^{64}` with ``s = seed`` and ``mix`` the
    finaliser of SplitMix64 (two xor-shifts and two multiplications by odd constants), a bijection
    of 64-bit words: changing any one word always changes the sum, the index makes it depend on
    the order, and another seed gives another lane. The compiled engine compares two lanes of ``q``
    and of ``v`` between runs to see whether anyone changed them (its ``_current`` check);
    one pass that LLVM vectorises, about 40 us for 3 MB (SHA-1 takes 1.4 ms).

    >>> import numpy as np
    >>> w = np.arange(4.0).view(np.uint64)
    >>> checksum(w, 0) == checksum(w.copy(), 0), checksum(w, 0) == checksum(w[::-1].copy(), 0)
    (True, False)
    """
    k = np.uint64(0x9E3779B97F4A7C15)
    m1 = np.uint64(0xBF58476D1CE4E5B9)
    m2 = np.uint64(0x94D049BB133111EB)
    s = np.uint64(seed)
    acc = np.uint64(0)
    for i in range(words.shape[0]):
        z = words[i] + k * np.uint64(i + 1) + s
        z = (z ^ (z >> np.uint64(30))) * m1
        z = (z ^ (z >> np.uint64(27))) * m2
        acc += z ^ (z >> np.uint64(31))
    return acc


@njit(cache=True)
def kick_drift(af, vf, qf, h, dt):
    """``v += a h`` then ``q += v dt`` on the flat (3 n_bodies,) views ``af, vf, qf``: velocity Verlet's half kick
    and drift, one loop that LLVM vectorises (the threaded driver runs it on blocks of bodies)."""
    for d in range(qf.shape[0]):
        vf[d] += af[d] * h
        qf[d] += vf[d] * dt


def box_array(boundary):
    r"""The kernels' box of a boundary: ``[lo_x, lo_y, L_x, L_y, periodic_x, periodic_y]`` (6,) float64, or None.

    ``boundary`` is a :class:`granular.boundaries.Periodic` (or None: no periodic axis, and the
    kernels run their code without a box). Along a non-periodic axis the length is stored as 0.0
    and never read (its flag is 0.0): the kernels branch on the flag, since the ``inf`` of
    ``Periodic.length`` would make :math:`L\,\mathrm{rint}(\Delta x/L)` an ``inf * 0 = NaN``.

    >>> from granular.boundaries import Periodic
    >>> box_array(Periodic(x=(-1.0, 3.0))).tolist()
    [-1.0, 0.0, 4.0, 0.0, 1.0, 0.0]
    >>> box_array(None) is None
    True
    """
    if boundary is None:
        return None
    out = np.zeros(6)
    for k in range(2):
        if boundary.periodic[k]:
            out[k] = float(boundary.lower[k])
            out[2 + k] = float(boundary.length[k])
            out[4 + k] = 1.0
    return out


@njit(cache=True, inline="always")
def min_image(d, L, periodic):
    r"""The minimum image :math:`d - L\,\mathrm{rint}(d/L)` of a separation ``d`` along an axis of length ``L``
    if ``periodic``, else ``d`` (the formula of :meth:`granular.boundaries.Periodic.minimum_image`)."""
    if periodic:
        return d - L * np.rint(d / L)
    return d


def shear_array(boundary, t: float = 0.0):
    r"""The kernels' shear of a boundary: ``[phase, velocity_jump, offset(t)]`` (3,) float64, or None.

    ``boundary`` is a :class:`granular.boundaries.LeesEdwards` (its images slide: ``boundary.shears``); for
    any other boundary (or None) there is no shear and the kernels compile without one. ``offset`` is
    :meth:`LeesEdwards.offset(t) <granular.boundaries.LeesEdwards.offset>` [length]; the drivers rewrite it
    before every evaluation (:func:`shear_offset`).

    >>> from granular.boundaries import LeesEdwards, Periodic
    >>> shear_array(LeesEdwards(x=(0.0, 10.0), y=(0.0, 4.0), shear_rate=0.5, phase=1.0), t=3.0).tolist()
    [1.0, 2.0, 7.0]
    >>> shear_array(Periodic(x=(0.0, 10.0))) is None
    True
    """
    if boundary is None or not getattr(boundary, "shears", False):
        return None
    return np.array([float(boundary.phase), float(boundary.velocity_jump), float(boundary.offset(t))])


@njit(cache=True)
def shear_offset(shear, Lx, t):
    r"""Write the offset :math:`\delta(t) = (\delta_0 + \dot\gamma L_y t) \bmod L_x` into ``shear[2]`` and return it.

    The float64 operations of :meth:`LeesEdwards.offset <granular.boundaries.LeesEdwards.offset>` in this
    order (``np.mod`` compiles to NumPy's floored remainder; this kernel has no fast-math, so no fused
    multiply-add): the same bits as the Python engines'.

    >>> import numpy as np
    >>> s = np.array([1.0, 2.0, 0.0])
    >>> float(shear_offset(s, 10.0, 3.0)), s.tolist()
    (7.0, [1.0, 2.0, 7.0])
    """
    d = np.mod(shear[0] + shear[1] * t, Lx)
    shear[2] = d
    return d


@njit(cache=True, inline="always")
def sheared_image(dx, dy, Lx, Ly, delta):
    r"""The sheared minimum image ``(dx*, dy*, k_y)`` of a separation in a Lees-Edwards box whose offset is ``delta``.

    :math:`k_y = \mathrm{rint}(\Delta y/L_y)`, :math:`\Delta y^* = \Delta y - k_y L_y`,
    :math:`\Delta x^* = \Delta x - k_y\delta`, then :math:`\Delta x^* - L_x\,\mathrm{rint}(\Delta x^*/L_x)`
    (:meth:`LeesEdwards.image <granular.boundaries.LeesEdwards.image>`'s formula; :math:`k_y` as a float).
    """
    ky = np.rint(dy / Ly)
    my = dy - Ly * ky
    mx = dx - ky * delta
    mx = mx - Lx * np.rint(mx / Lx)
    return mx, my, ky


@njit(cache=True)
def wrap_sheared(q, v, box, shear, t, jumps):
    r"""The wrap rule of a Lees-Edwards box at time ``t``, in place: centres ``q`` and x velocities ``v`` (n_bodies, 3).

    First the offset :math:`\delta(t)` (:func:`shear_offset`, into ``shear[2]``: the evaluation that follows
    reads it); then per body :math:`k = \lfloor (y - lo_y)/L_y\rfloor`, :math:`y \to y - kL_y`,
    :math:`x \to x - k\delta`, :math:`v_x \to v_x - k\dot\gamma L_y`, :math:`x \to x - L_x\lfloor (x -
    lo_x)/L_x\rfloor` (:meth:`LeesEdwards.wrap_state <granular.boundaries.LeesEdwards.wrap_state>`: these
    float64 operations in this order, so the same bits), and :math:`k` is added to ``jumps[b]`` (n_bodies,)
    for the ledger (:func:`jump_work`). Returns how many bodies crossed the y edge.
    """
    lx = box[0]
    ly = box[1]
    Lx = box[2]
    Ly = box[3]
    delta = shear_offset(shear, Lx, t)
    vj = shear[1]
    crossed = 0
    for b in range(q.shape[0]):
        k = np.floor((q[b, 1] - ly) / Ly)
        q[b, 1] = q[b, 1] - Ly * k
        xb = q[b, 0] - k * delta
        v[b, 0] = v[b, 0] - k * vj             # (for every body, as wrap_state: v - 0 vj can turn a -0.0 into 0.0)
        if k != 0.0:
            jumps[b] += k
            crossed += 1
        q[b, 0] = xb - Lx * np.floor((xb - lx) / Lx)
    return crossed


@njit(cache=True)
def jump_work(v, kin, jumps, vj):
    r"""The kinetic energy the x-velocity jumps of the wraps gave the bodies [energy]; clears ``jumps``.

    :math:`\sum_b \tfrac12 m_b\,[v_{x,b}^2 - (v_{x,b} + k_b\dot\gamma L_y)^2]` over the bodies that crossed
    (``jumps[b] = k_b != 0``; ``kin[b, 0]`` the mass of a free body, 0 for a fixed one), with the velocities
    ``v`` at the end of the step: :func:`granular.ledger.boundary_jump_work`, booked under ``work_walls``.
    """
    w = 0.0
    for b in range(v.shape[0]):
        k = jumps[b]
        if k != 0.0:
            vx = v[b, 0]
            before = vx + k * vj
            w += kin[b, 0] * (vx * vx - before * before)
            jumps[b] = 0.0
    return 0.5 * w


@njit(cache=True)
def wrap_bodies(q, box):
    r"""Body centres ``q`` (n_bodies, 3) back into the box, in place: :math:`x \to x - L\,\lfloor (x - lo)/L\rfloor`
    along each periodic axis of ``box`` (:func:`box_array`; the formula of
    :meth:`granular.boundaries.Periodic.wrap`, so the same bits; a non-finite centre stays non-finite, for the
    divergence check to see). The drivers call it before every evaluation (the wrap rule of
    :mod:`granular.engine.base`)."""
    for k in range(2):
        if box[4 + k] != 0.0:
            lo = box[k]
            L = box[2 + k]
            for b in range(q.shape[0]):
                xb = q[b, k]
                q[b, k] = xb - L * np.floor((xb - lo) / L)


@njit(cache=True)
def place_sites(q, sb, off, rigid, x, z0, box=None, shear=None):
    """:func:`site_positions` and, in the same pass, the largest squared displacement of a site since ``z0`` (its
    centre at the last neighbour build), which the drivers' skin check takes. With a ``box``
    (:func:`box_array`) the displacement is its minimum image: a site whose body was wrapped across the
    box has not moved by a box length; with a ``shear`` (:func:`shear_array`) its sheared minimum image at
    the current offset ``shear[2]`` (as the numpy engine measures it)."""
    worst = 0.0
    if shear is not None:
        Lx = box[2]
        Ly = box[3]
        delta = shear[2]
        for s in range(sb.shape[0]):
            place_site(q, sb[s], s, off, rigid, x)
            ddx, ddy, _ = sheared_image(x[s, 0] - z0[s, 0], x[s, 1] - z0[s, 1], Lx, Ly, delta)
            worst = max(worst, ddx * ddx + ddy * ddy)
        return worst
    if box is not None:
        px = box[4] != 0.0
        py = box[5] != 0.0
        Lx = box[2]
        Ly = box[3]
        for s in range(sb.shape[0]):
            place_site(q, sb[s], s, off, rigid, x)
            ddx = min_image(x[s, 0] - z0[s, 0], Lx, px)
            ddy = min_image(x[s, 1] - z0[s, 1], Ly, py)
            worst = max(worst, ddx * ddx + ddy * ddy)
        return worst
    for s in range(sb.shape[0]):
        place_site(q, sb[s], s, off, rigid, x)
        ddx = x[s, 0] - z0[s, 0]
        ddy = x[s, 1] - z0[s, 1]
        worst = max(worst, ddx * ddx + ddy * ddy)
    return worst


@njit(cache=True)
def _grid(p, n, cell, max_cells):
    """A counting-sort cell grid of the ``n`` points ``p`` (n, 2): (x0, y0, cell, nx, ny, cell_start, items).

    :func:`granular.engine.grid.serial_grid` without a box (square cells from the points' corner), its
    ``cell_y`` (equal to ``cell``) left out.
    """
    x0, y0, c, _, nx, ny, counts, items = serial_grid(p, n, cell, max_cells, None)
    return x0, y0, c, nx, ny, counts, items


@njit(cache=True)
def _pgrid(p, n, cell, max_cells, box):
    r"""The cell grid of :func:`_grid` in a periodic box: ``(x0, y0, cell_x, cell_y, nx, ny, cell_start, items)``.

    Along a periodic axis of ``box`` (:func:`box_array`) the grid spans the box, :math:`[lo, lo + L)`, in
    a whole number of cells, :math:`n = \lfloor L / \text{cell} \rfloor` (so each is at least ``cell``
    wide) if that is at least 3, else one cell across the box (the neighbour cells :math:`c - 1, c, c + 1`
    taken modulo :math:`n` are then three distinct cells, or the one); a point's cell is taken modulo
    :math:`n`, so a site outside the box (a dimer's site across the boundary) falls in its image's cell.
    Along a non-periodic axis the grid spans the points, as :func:`_grid`'s does. :func:`build_lists` gives
    it ``16 n + 64`` cells at most (a box spans the box, not the grains: a dilute gas needs more cells
    per grain than a pile); a box larger still (grains filling less than about 3 % of it) gets cells
    doubled in size until they fit, which slows the search but does not change the list.
    (:func:`granular.engine.grid.serial_grid` with the box.)
    """
    return serial_grid(p, n, cell, max_cells, box)


@njit(cache=True, inline="always")
def cell_span(c, n, periodic):
    """The neighbour cells of cell ``c`` along one axis of a grid of ``n`` cells, as a range ``[a, b)`` of raw cell
    numbers (mapped into the grid by :func:`cell_wrap`): ``c - 1 .. c + 1`` clipped to the grid, or, along a
    periodic axis, taken modulo ``n`` (``n >= 3``), or the one cell (``n == 1``)."""
    if periodic:
        if n >= 3:
            return c - 1, c + 2
        return 0, 1
    return max(c - 1, 0), min(c + 2, n)


@njit(cache=True, inline="always")
def cell_wrap(g, n, periodic):
    """Raw cell number ``g`` of :func:`cell_span` into the grid of ``n`` cells: modulo ``n`` along a periodic axis."""
    if periodic:
        return g % n
    return g


@njit(cache=True, inline="always")
def _isort(buf, m, a0=0):
    """Insertion sort of ``buf[a0:a0 + m]`` (the few candidates of one site), in place."""
    for a in range(a0 + 1, a0 + m):
        val = buf[a]
        b = a - 1
        while b >= a0 and buf[b] > val:
            buf[b + 1] = buf[b]
            b -= 1
        buf[b + 1] = val


@njit(cache=True)
def list_capacity(rows):
    """The capacity :func:`build_lists` gives a list that had ``rows`` rows: ``rows + rows // 8 + 64``.

    >>> int(list_capacity(800))
    964
    """
    return rows + rows // 8 + 64


@njit(cache=True)
def first_capacity(old_start, old_j, ns):
    """The capacity a new list of ``ns`` sites starts with, before any growth (see :func:`build_lists`).

    :func:`list_capacity` of the old list's rows, or the old capacity again while that is at most an eighth
    above (the candidates change little between builds, and the same size again lets the allocator reuse the
    block just freed instead of growing the heap); with no old rows the length of ``old_j`` if it has one (a
    capacity hint: the engine passes its last list's ``J`` with an empty ``old_start`` after a re-sort), else
    4 rows per site; at least 16.

    >>> import numpy as np
    >>> int(first_capacity(np.array([0, 500, 800]), np.zeros(970, np.int32), 2))   # 964 <= 970 <= 964 + 120
    970
    >>> int(first_capacity(np.zeros(0, np.int64), np.zeros(0, np.int32), 10))
    40
    """
    n_old = old_start[ns] if old_start.shape[0] == ns + 1 else 0
    if n_old > 0:
        cap = list_capacity(n_old)
        if cap <= old_j.shape[0] <= cap + cap // 8:
            cap = old_j.shape[0]
    elif old_j.shape[0] > 0:                  # no old rows but an old J: its length is the capacity to use
        cap = old_j.shape[0]
    else:
        cap = 4 * ns
    return max(cap, 16)


@njit(cache=True)
def list_start(m, cap):
    r"""The CSR ``start`` (n_sites + 1,) of a list whose site ``i`` has ``m[i]`` rows, and its capacity.

    :math:`\mathrm{start}[i + 1] = \mathrm{start}[i] + m_i` (int64), and the capacity ``cap`` (from
    :func:`first_capacity`) grown by half, or to the rows so far plus 16 if that is more, at every site whose
    rows would pass it: the capacity a list appended to site by site would have grown to. Returns
    ``(start, cap)``.

    >>> import numpy as np
    >>> start, cap = list_start(np.array([10, 10, 10, 10, 10]), 45)
    >>> start.tolist(), int(cap)            # 50 rows pass 45: 45 + 22 = 67 (more than 50 + 16)
    ([0, 10, 20, 30, 40, 50], 67)
    >>> int(list_start(np.array([10, 0, 9]), 16)[1])    # 19 pass 16: 16 + 8 = 24, less than 19 + 16 = 35
    35
    """
    ns = m.shape[0]
    start = np.zeros(ns + 1, np.int64)
    for i in range(ns):
        if start[i] + m[i] > cap:
            cap = max(cap + cap // 2, start[i] + m[i] + 16)
        start[i + 1] = start[i] + m[i]
    return start, cap


@njit(cache=True, inline="always")
def carry_rows(lo, hi, T, src, start, out_j, out_h, old_start, old_j, old_h):
    """Copy the candidates of sites ``lo <= i < hi`` from the scratch ``T`` (from ``T[src]`` on, site after site) into the
    list ``out_j`` at ``start[i]``, and carry each pair's contact memory from the old list into ``out_h``.

    Both lists sort a site's partners, so the old rows of site ``i`` (``old_start[i] .. old_start[i + 1]``) are
    walked once beside the new ones (a merge walk): a pair found there keeps its ``k`` memory values, a new pair
    keeps the zeros ``out_h`` was made with. An ``old_start`` that does not cover site ``i`` carries nothing.
    The serial build runs it on all sites, the threaded one on each chunk's (the same rows, the same values).
    """
    k = out_h.shape[0]
    for i in range(lo, hi):
        dst = start[i]
        o = old_start[i] if i < old_start.shape[0] - 1 else 0
        oe = old_start[i + 1] if i < old_start.shape[0] - 1 else 0
        for a in range(start[i + 1] - start[i]):
            j = T[src + a]
            out_j[dst + a] = j
            while o < oe and old_j[o] < j:        # both sorted: a merge walk
                o += 1
            if o < oe and old_j[o] == j:
                for r in range(k):
                    out_h[r, dst + a] = old_h[r, o]
        src += start[i + 1] - start[i]


@njit(cache=True)
def largest(a):
    """The largest entry of the 1-D ``a`` and 0.0 (0.0 for an empty array): the largest site or wall-sphere radius.

    >>> import numpy as np
    >>> float(largest(np.array([0.5, 2.0, 1.0]))), float(largest(np.zeros(0)))
    (2.0, 0.0)
    """
    out = 0.0
    for s in range(a.shape[0]):
        out = max(out, a[s])
    return out


@njit(cache=True, inline="always")
def sheared_place(xs, ys, box, delta):
    r"""The sheared-wrapped place of a point in a Lees-Edwards box of offset ``delta``: :math:`k = \lfloor (y - lo_y)/L_y
    \rfloor`, :math:`y - kL_y`, and :math:`x - k\delta` into the box along x (:func:`wrap_sheared`'s formula, on a site)."""
    kk = np.floor((ys - box[1]) / box[3])
    xw = xs - kk * delta
    return xw - box[2] * np.floor((xw - box[0]) / box[2]), ys - box[3] * kk


@njit(cache=True)
def site_cells(x, cell, box, shear):
    """The sites' cell grid of the serial build: ``(x0, y0, cell_x, cell_y, nx, ny, start, items)``.

    :func:`_grid` of the sites ``x`` (at most ``4 n + 64`` cells) without a ``box``; :func:`_pgrid` (``16 n + 64``)
    with one; with a ``shear`` too, the sites binned at their sheared-wrapped places (:func:`sheared_place`).
    The threaded build takes the same grid from :func:`granular.engine.grid.site_grid`.
    """
    ns = x.shape[0]
    if box is None:
        x0, y0, c, nx, ny, cstart, items = _grid(x, ns, cell, 4 * ns + 64)
        return x0, y0, c, c, nx, ny, cstart, items
    if shear is None:
        return _pgrid(x, ns, cell, 16 * ns + 64, box)
    W = np.empty((ns, 2))
    for s in range(ns):
        W[s, 0], W[s, 1] = sheared_place(x[s, 0], x[s, 1], box, shear[2])
    return _pgrid(W, ns, cell, 16 * ns + 64, box)


@njit(cache=True)
def wall_cells(E, cell):
    """The grid of the rough walls' spheres ``E`` (n_elements, 2), as :func:`site_cells` gives the sites' (``cell_y`` the
    same as ``cell_x``): :func:`_grid`, at most ``4 n + 64`` cells, never periodic (walls are where they are)."""
    x0, y0, c, nx, ny, estart, eitems = _grid(E, E.shape[0], cell, 4 * E.shape[0] + 64)
    return x0, y0, c, c, nx, ny, estart, eitems


@njit(cache=True)
def row_bound(g, eg, ns, ne, nf):
    """The most candidates one site can have: 9 cells of the fullest cell of the sites' grid ``g`` and of the walls'
    ``eg`` (no more than ``ns + ne``), and every flat wall, plus one (the scratch one site's search may need)."""
    most = 0
    cs = g[6]
    for c in range(cs.shape[0] - 1):
        most = max(most, cs[c + 1] - cs[c])
    emost = 0
    es = eg[6]
    for c in range(es.shape[0] - 1):
        emost = max(emost, es[c + 1] - es[c])
    return min(9 * most + 9 * emost, ns + ne) + nf + 1


@njit(cache=True, inline="always")
def _cell_candidates(i, xi, yi, ri, bi, P, R, gf, gstart, gitems, kx, ky, Lx, Ly, box, sites, shift, skin, sb, fixed,
                     any_fixed, T, pos, end):
    r"""The partners of site ``i`` among the points ``P`` (radii ``R``) of the grid ``g``, appended to ``T`` from ``pos``.

    The 3 x 3 cells around the site's cell (:func:`cell_span`, :func:`cell_wrap`: modulo the grid along a
    periodic axis ``kx``, ``ky``), each cell's points in ascending order; a point ``j`` is a candidate when its gap
    is below the skin, :math:`|\mathbf r_j - \mathbf r_i| < r_i + r_j + \text{skin}` (minimum-image separations in
    a ``box`` along ``kx``, ``ky``). With ``sites`` (the other sites) only ``j > i`` (each pair once), not of the
    site's body ``bi``, not two fixed bodies; ``shift`` is added to the index (``n_sites`` for wall spheres).
    Writes ``T[pos]`` only while ``pos < end`` and counts on: returns the new ``pos``, past ``end`` if ``T``
    was too short. Unsorted (the caller sorts).
    """
    cx = int(math.floor((xi - gf[0]) / gf[2]))
    cy = int(math.floor((yi - gf[1]) / gf[3]))
    gnx = gf[4]
    gny = gf[5]
    if box is not None:
        cx = cell_wrap(cx, gnx, kx)
        cy = cell_wrap(cy, gny, ky)
    ya, yb = cell_span(cy, gny, ky)
    xa, xb = cell_span(cx, gnx, kx)
    for gyr in range(ya, yb):
        gy = cell_wrap(gyr, gny, ky)
        for gxr in range(xa, xb):
            c = gy * gnx + cell_wrap(gxr, gnx, kx)
            for a in range(gstart[c], gstart[c + 1]):
                j = gitems[a]
                if sites:                             # each pair once, not within a body, not two fixed bodies
                    if j <= i:
                        continue
                    bj = sb[j]
                    if bj == bi or (any_fixed and fixed[bi] and fixed[bj]):
                        continue
                dx = P[j, 0] - xi
                dy = P[j, 1] - yi
                if box is not None:                   # (kx, ky False for the walls: the identity)
                    dx = min_image(dx, Lx, kx)
                    dy = min_image(dy, Ly, ky)
                lim = ri + R[j] + skin
                if dx * dx + dy * dy < lim * lim:
                    if pos < end:
                        T[pos] = j + shift
                    pos += 1
    return pos


@njit(cache=True, inline="always")
def _sheared_candidates(i, x, rad, sb, fixed, any_fixed, skin, gf, cstart, items, box, delta, T, pos, end):
    """The site partners ``j > i`` of site ``i`` in a Lees-Edwards box of offset ``delta`` (see :func:`build_lists`),
    appended to ``T`` from ``pos`` as :func:`_cell_candidates` appends (written while ``pos < end``; returns the new
    ``pos``). ``gf, cstart, items`` are the grid of the sites at their sheared-wrapped places (:func:`site_cells`)."""
    xi = x[i, 0]
    yi = x[i, 1]
    ri = rad[i]
    bi = sb[i]
    x0, y0, cx_, cy_, nx, ny = gf
    Lx = box[2]
    Ly = box[3]
    wx, wy = sheared_place(xi, yi, box, delta)
    cy = int(math.floor((wy - y0) / cy_)) % ny
    if ny >= 3:
        ya, yb = cy - 1, cy + 2
    else:
        ya, yb = 0, 1
    for gyr in range(ya, yb):
        gy = gyr % ny
        px_ = wx                                      # the x place whose cells hold the partners of this row
        if ny >= 3:
            if gyr < 0:                               # the row below the box: its images sit at x - delta
                px_ = wx + delta
            elif gyr >= ny:                           # the row above: at x + delta
                px_ = wx - delta
        cx = int(math.floor((px_ - x0) / cx_))
        if ny >= 3 and nx >= 3:
            xa, xb = cx - 1, cx + 2
        else:                                         # (one row, or one column: the whole row, each site once)
            xa, xb = 0, nx
        for gxr in range(xa, xb):
            c = gy * nx + (gxr % nx)
            for a in range(cstart[c], cstart[c + 1]):
                j = items[a]
                if j <= i:
                    continue
                bj = sb[j]
                if bj == bi or (any_fixed and fixed[bi] and fixed[bj]):
                    continue
                dx, dy, _ = sheared_image(x[j, 0] - xi, x[j, 1] - yi, Lx, Ly, delta)
                lim = ri + rad[j] + skin
                if dx * dx + dy * dy < lim * lim:
                    if pos < end:
                        T[pos] = j
                    pos += 1
    return pos


@njit(cache=True, inline="always")
def _flat_candidates(xi, yi, ri, fA, fE, skin, base, T, pos, end):
    """The flat walls ``w`` whose segment ``fA[w] + s fE[w]`` comes closer than ``r_i + skin`` to the site at ``(xi, yi)``
    (the closest point, :func:`_closest`), appended to ``T`` from ``pos`` as ``base + w`` in ascending ``w`` (written
    while ``pos < end``; returns the new ``pos``)."""
    for w in range(fA.shape[0]):
        qx, qy = _closest(xi, yi, fA[w, 0], fA[w, 1], fE[w, 0], fE[w, 1])
        dx = qx - xi
        dy = qy - yi
        if math.sqrt(dx * dx + dy * dy) < ri + skin:
            if pos < end:
                T[pos] = base + w
            pos += 1
    return pos


@njit(cache=True, inline="always")
def site_candidates(i, x, rad, sb, fixed, any_fixed, skin, gf, gstart, gitems, ef, estart, eitems, E, er, fA, fE, box,
                    axes, shear, T, pos, end):
    """All candidates of site ``i``, in the list's order, appended to the scratch ``T`` from ``pos``: returns the new ``pos``.

    First the other sites (:func:`_cell_candidates` over the sites' grid: its frame ``gf = (x0, y0, cell_x,
    cell_y, nx, ny)`` and its arrays ``gstart, gitems``, see :func:`site_cells`; or :func:`_sheared_candidates`
    with a ``shear``), sorted (:func:`_isort`); then the rough walls' spheres (over their grid ``ef, estart,
    eitems``, as ``n_sites + element``), sorted; then the flat walls (:func:`_flat_candidates`, ``n_sites + n_elements +
    wall``). ``axes`` are ``box``'s periodic axes (:func:`granular.engine.grid.box_axes`). Writes only below
    ``end``; a returned ``pos`` past ``end`` says ``T`` was too short (the rows then are not valid). The one
    search of both builds: the serial :func:`build_lists` runs it site after site, the threaded
    :func:`granular.engine.parallel.build_lists` on each chunk's sites.
    """
    ns = x.shape[0]
    ne = E.shape[0]
    xi = x[i, 0]
    yi = x[i, 1]
    ri = rad[i]
    bi = sb[i]
    px, py, Lx, Ly = axes
    m0 = pos
    if shear is not None:                             # a sheared box: the site's rows, that across the y edge shifted
        pos = _sheared_candidates(i, x, rad, sb, fixed, any_fixed, skin, gf, gstart, gitems, box, shear[2], T, pos,
                                  end)
    else:
        pos = _cell_candidates(i, xi, yi, ri, bi, x, rad, gf, gstart, gitems, px, py, Lx, Ly, box, True, 0, skin, sb,
                               fixed, any_fixed, T, pos, end)
    if pos > end:
        return pos
    _isort(T, pos - m0, m0)
    if ne > 0:
        m0 = pos
        pos = _cell_candidates(i, xi, yi, ri, bi, E, er, ef, estart, eitems, False, False, Lx, Ly, box, False, ns,
                               skin, sb, fixed, any_fixed, T, pos, end)
        if pos > end:
            return pos
        _isort(T, pos - m0, m0)
    return _flat_candidates(xi, yi, ri, fA, fE, skin, ns + ne, T, pos, end)


@njit(cache=True)
def build_lists(x, rad, sb, fixed, any_fixed, skin, E, er, fA, fE, old_start, old_j, old_h, box=None, shear=None):
    r"""Rebuild the candidate list (gap below ``skin``), memory carried over by pair.

    One CSR table by site: ``start`` (n_sites + 1), partners ``J`` and memory ``H`` (k, capacity).
    A partner index ``j`` is a site (``j < n_sites``, and then ``j > i``), a rough-wall sphere
    (``n_sites + element``) or a flat wall (``n_sites + n_elements + wall``); each site's partners
    are sorted, so sites come first, then spheres, then flat walls. Site pairs of one body and
    pairs of two fixed bodies are left out. Returns ``(start, J, H)``: ``start`` int64, ``J`` int32
    (a partner index is below ``n_sites + n_elements + n_flat_walls``, far below :math:`2^{31}` for
    any scene that fits in memory; 4 bytes a row less for the contact loop to stream), ``H`` float64.

    Four steps, one helper each, which the threaded :func:`granular.engine.parallel.build_lists` shares:

    1. the grids: the sites' (:func:`site_cells`, side :math:`2 r_{max}` + skin) and the wall spheres'
       (:func:`wall_cells`, side :math:`r_{max} + r^{wall}_{max}` + skin);
    2. the search, site after site (:func:`site_candidates`): each site's partners, sorted, appended to
       one scratch array ``T`` (int32), which grows by half when it has less room than one site can need
       (:func:`row_bound`); ``m[i]`` the count of site ``i``;
    3. the CSR ``start`` and the capacity (:func:`list_start`);
    4. the rows copied into ``J`` and the memory carried from the old list into ``H``
       (:func:`carry_rows`: a merge walk of the two sorted rows of each site).

    Memory: ``J`` and ``H`` have the capacity :func:`first_capacity` (:func:`list_capacity` of the old
    list's length: its length plus an eighth plus 64 rows, or the old capacity again while that is at
    most an eighth above, so equal sizes let the allocator reuse the freed block; with no old rows, the
    length of ``old_j`` if it has one, a capacity hint: the engine passes its last list's ``J`` with an
    empty ``old_start`` after a re-sort; else 4 rows per site), grown by half where the rows pass it
    (:func:`list_start`: the capacity an append site by site would reach). So they hold ``start[-1]``
    rows and some spare (the rows past ``start[-1]`` are never read). The scratch ``T`` (4 bytes a row,
    freed on return) is the price of appending nothing per site: an earlier version appended each
    site's rows to ``J`` and ``H`` as it went, a function returning the two arrays per site, and took
    3.6-4.0 ms a build where this takes 2.0-2.4 ms (the 16 000-disk pour after 1 000 steps, one thread,
    a busy machine; ``benchmarks/threads_phases.py``). The threaded build run on one thread takes
    1.0-1.4 ms there: the same search compiled inside a ``prange`` body runs faster than in a plain
    function (measured: the same :func:`_search_run` called from a one-chunk ``prange`` took 1.5-1.8 ms,
    called from a serial kernel 3.2 ms; NumPy's error model, which the chunks have, was most of the
    difference, and :func:`_search_run` now has it too).

    With a ``box`` (:func:`box_array`) the sites' grid is :func:`_pgrid`'s (whole cells across each
    periodic axis, neighbour cells modulo the grid) and a site pair's gap is taken from the minimum image
    of its separation; the wall spheres' grid and the flat walls are searched where the site is (walls
    are not periodic). The list is the same set of pairs, sorted the same way, whatever the grid: the
    contact loop's sums do not depend on it.

    With a ``shear`` too (a Lees-Edwards box, :func:`shear_array`, its offset :math:`\delta` = ``shear[2]``
    the current one) the sites are binned at their sheared-wrapped places (:func:`wrap_sheared`'s formula on
    the site: :math:`y - kL_y`, :math:`x - k\delta` into the box), and a site's three rows of cells are searched
    around its place, except a row across the y edge: the images in the row above sit :math:`+\delta` along x,
    those below :math:`-\delta`, so the three cells of that row are those around :math:`x \mp \delta` (one
    extra shift, no extra cell: the cells are taken around the shifted place, not shifted by whole cells). A
    box fewer than three cells high (one row) is searched whole along x. A pair's gap is that of its sheared
    minimum image (:func:`sheared_image`), so the list holds the pairs of the contact loop.
    """
    ns = x.shape[0]
    rmax = largest(rad)
    g = site_cells(x, 2.0 * rmax + skin, box, shear)      # the sites' grid (side 2 r_max + skin)
    eg = wall_cells(E, rmax + largest(er) + skin)          # the wall spheres' (side r_max + er_max + skin)
    bound = row_bound(g, eg, ns, E.shape[0], fA.shape[0])
    cap = first_capacity(old_start, old_j, ns)
    T = np.empty(cap + bound, np.int32)                    # the candidates, site after site
    m = np.empty(ns, np.int64)
    pos = 0
    i = 0
    while i < ns:                                          # (runs of sites while T has room for the most one can have)
        pos, i = _search_run(i, x, rad, sb, fixed, any_fixed, skin, g[:6], g[6], g[7], eg[:6], eg[6], eg[7], E, er, fA,
                             fE, box, shear, T, pos, bound, m)
        if i < ns:
            T = _grown(T, pos, pos + 2 * bound)
    start, cap = list_start(m, cap)
    out_j = np.empty(cap, np.int32)                        # (32-bit partners: 4 bytes a row less to stream)
    out_h = np.zeros((old_h.shape[0], cap))
    carry_rows(0, ns, T, 0, start, out_j, out_h, old_start, old_j, old_h)
    return start, out_j, out_h


@njit(cache=True)
def _grown(T, pos, need):
    """A copy of the scratch ``T`` with its first ``pos`` entries, at least ``need`` long (half as long again)."""
    out = np.empty(max(T.shape[0] + T.shape[0] // 2, need), T.dtype)
    out[:pos] = T[:pos]
    return out


@njit(cache=True, error_model="numpy")
def _search_run(i0, x, rad, sb, fixed, any_fixed, skin, gf, gstart, gitems, ef, estart, eitems, E, er, fA, fE, box,
                shear, T, pos, bound, m):
    """:func:`site_candidates` of the sites from ``i0`` on, into ``T`` from ``pos`` (``m[i]`` each site's count), while
    ``T`` has room for ``bound`` more; returns ``(pos, i)``, ``i`` the first site not searched (``n_sites`` when all
    were). A site with more than ``bound`` (a sheared box one row high) is searched again once ``T`` has grown.

    Compiled with NumPy's error model, as Numba compiles the threaded build's chunks (``prange`` bodies): a
    division or modulo by zero is not checked (the cells' sides and counts are positive), which keeps the
    checks and their exception paths out of the search loop; the search took 3.9 ms of a 16 000-disk pour
    with Python's model, 2.5 ms with NumPy's (the same candidates: the model changes only what a zero divisor
    does)."""
    ns = x.shape[0]
    end = T.shape[0]
    axes = box_axes(box)                                   # (inlined: constants without a box, branches folded)
    for i in range(i0, ns):
        if pos + bound > end:
            return pos, i
        p0 = pos
        pos = site_candidates(i, x, rad, sb, fixed, any_fixed, skin, gf, gstart, gitems, ef, estart, eitems, E, er, fA,
                              fE, box, axes, shear, T, p0, end)
        if pos > end:                                      # (more than the bound: grow, search it again)
            return p0, i
        m[i] = pos - p0
    return pos, ns


@njit(cache=True, inline="always")
def _closest(px, py, ax, ay, exx, eyy):
    """Closest point of the segment ``A + s E`` (``s`` in [0, 1]) to ``(px, py)``."""
    s = ((px - ax) * exx + (py - ay) * eyy) / (exx * exx + eyy * eyy)
    s = min(max(s, 0.0), 1.0)
    return ax + s * exx, ay + s * eyy


@njit(cache=True, inline="always")
def _wall_point(t, M, WK, w, px, py):
    """World position of wall ``w``'s frame point ``(px, py)`` at ``t`` (``WK`` placed), and its rotation's cos, sin."""
    phi = M[w, 2] * (min(max(t, M[w, 5]), M[w, 6]) - M[w, 5])
    c = math.cos(phi)
    sn = math.sin(phi)
    dx = px - M[w, 0]
    dy = py - M[w, 1]
    return WK[w, 0] + (c * dx - sn * dy), WK[w, 1] + (sn * dx + c * dy), c, sn


@njit(cache=True)
def place_walls(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK):
    r"""Wall elements at time ``t``: sphere centres ``E`` and flat segments ``fA + s fE``, from the wall frame.

    Each wall ``w`` has a motion ``M[w] = [pivot_x, pivot_y, rate, v_x, v_y, start, stop]``
    (a :class:`~granular.walls.Rotation` has ``v = 0``, a :class:`~granular.walls.Translation`
    ``rate = 0``, a static wall both): with :math:`\tau = \mathrm{clip}(t, start, stop) - start`,
    the angle is :math:`\phi = rate\,\tau`, the shift :math:`\mathbf u = \mathbf v\,\tau`, and a
    wall-frame point :math:`\mathbf c` is at :math:`\mathbf P + R(\phi)(\mathbf c - \mathbf P) + \mathbf u`.
    ``WK[w] = [P_x + u_x, P_y + u_y, omega, u'_x, u'_y]`` are the wall's kinematics at ``t``: the
    velocity of the wall material at a point ``p`` is :math:`\mathbf u' + \omega\times(\mathbf p - \mathbf P - \mathbf u)`.
    """
    for w in range(M.shape[0]):
        start = M[w, 5]
        stop = M[w, 6]
        tau = min(max(t, start), stop) - start
        moving = start <= t < stop
        WK[w, 0] = M[w, 0] + M[w, 3] * tau
        WK[w, 1] = M[w, 1] + M[w, 4] * tau
        WK[w, 2] = M[w, 2] if moving else 0.0
        WK[w, 3] = M[w, 3] if moving else 0.0
        WK[w, 4] = M[w, 4] if moving else 0.0
    for e in range(C0.shape[0]):
        E[e, 0], E[e, 1], _, _ = _wall_point(t, M, WK, e_wall[e], C0[e, 0], C0[e, 1])
    for a in range(fS.shape[0]):
        fA[a, 0], fA[a, 1], c, sn = _wall_point(t, M, WK, f_wall[a], fS[a, 0], fS[a, 1])
        fE[a, 0] = c * fD[a, 0] - sn * fD[a, 1]
        fE[a, 1] = sn * fD[a, 0] + c * fD[a, 1]


@njit(cache=True)
def wall_displacement(M, reach, t0, t1):
    """An upper bound on how far any wall point moved between ``t0`` and ``t1`` (as ``Wall.displacement_bound``)."""
    worst = 0.0
    for w in range(M.shape[0]):
        ta = min(max(t0, M[w, 5]), M[w, 6]) - M[w, 5]
        tb = min(max(t1, M[w, 5]), M[w, 6]) - M[w, 5]
        dx = M[w, 3] * (tb - ta)
        dy = M[w, 4] * (tb - ta)
        worst = max(worst, math.sqrt(dx * dx + dy * dy) + abs(M[w, 2] * (tb - ta)) * reach[w])
    return worst


@njit(cache=True, inline="always")
def _gravity_power(v, weight):
    r"""The power of gravity on the bodies, :math:`\sum_b \mathbf w_b\cdot\mathbf v_b` (``weight`` (n_bodies, 2) the
    weights :math:`m_b\mathbf g`, zero on a fixed body), in body order."""
    wg = 0.0
    for b in range(v.shape[0]):
        wg += weight[b, 0] * v[b, 0] + weight[b, 1] * v[b, 1]
    return wg


@njit(cache=True, inline="always")
def _side_i_velocity(v, bi, cb, c):
    r"""Contact ``c``'s side *i*: the velocity of body ``bi``'s material at the contact point, :math:`\mathbf v_i +
    \omega_i\times\mathbf a_i` (``cb[c, 2:4]`` the branch vector :math:`\mathbf a_i`), and :math:`\omega_i`."""
    oi = v[bi, 2]
    return v[bi, 0] - oi * cb[c, 3], v[bi, 1] + oi * cb[c, 2], oi


@njit(cache=True, inline="always")
def _site_j_velocity(v, bj, cb, c, shear):
    r"""Contact ``c``'s side *j*, a site of body ``bj``: its material velocity at the contact point (branch vector
    ``cb[c, 4:6]``), :math:`\omega_j`, and the power of the sliding images (0.0 without a ``shear``).

    In a Lees-Edwards box *j*'s image :math:`k_y` rows away (``cb[c, N_RECORD]``) moves :math:`-k_y\dot\gamma L_y`
    faster along x; the images do the work :math:`F_x\,(-k_y\dot\gamma L_y)` through the force on side *i*
    (:math:`F_x = -f_n n_x - f_t n_y`, ``cb[c, 10]`` and ``cb[c, 7]``).
    """
    oj = v[bj, 2]
    vjx = v[bj, 0]
    dpw = 0.0
    if shear is not None:                       # (j's image k_y rows away: -k_y gamma Ly faster along x)
        dvj = -cb[c, N_RECORD] * shear[1]
        vjx = vjx + dvj
        dpw = (-cb[c, 10] * cb[c, 0] - cb[c, 7] * cb[c, 1]) * dvj
    return vjx - oj * cb[c, 5], v[bj, 1] + oj * cb[c, 4], oj, dpw


@njit(cache=True, inline="always")
def _wall_j_velocity(WK, w, cb, c):
    r"""Contact ``c``'s side *j*, wall ``w``: the wall material's velocity at the contact point ``cb[c, 8:10]``,
    :math:`\mathbf u' + \omega\times(\mathbf p - \mathbf P - \mathbf u)` (``WK[w]``, :func:`place_walls`), its
    :math:`\omega`, and the wall's power :math:`\mathbf F\cdot\mathbf u_{wall}` through the force
    :math:`\mathbf F = -f_n\hat n + f_t\hat t` on the grain."""
    oj = WK[w, 2]
    uwx = WK[w, 3] - oj * (cb[c, 9] - WK[w, 1])
    uwy = WK[w, 4] + oj * (cb[c, 8] - WK[w, 0])
    fn = cb[c, 10]
    ft = cb[c, 7]
    nx = cb[c, 0]
    ny = cb[c, 1]
    return uwx, uwy, oj, (-fn * nx - ft * ny) * uwx + (-fn * ny + ft * nx) * uwy


@njit(cache=True)
def powers(v, weight, cb, cbi, cbj, nc, WK, roll, out, shear=None):
    r"""Ledger powers at the end of a step into ``out`` (5,): gravity, walls, normal dashpot, friction, rolling.

    The contact geometry and forces are the step's last evaluation (``cb``); the relative
    velocities at the contact points are taken with the full-step velocities ``v`` (and the walls'
    kinematics ``WK`` at the evaluation time); a wall does the work :math:`\mathbf F\cdot\mathbf v_{wall}`
    through the force :math:`\mathbf F` on the grain, and a rolling couple the power
    :math:`\tau_i(\omega_i - \omega_j)` (only when ``roll`` is not None, as in :func:`forces`; the
    buffer then has :data:`N_RECORD` columns, else one fewer). The first ``nc`` entries are read; an entry
    with ``cbi < 0`` is not a contact and is skipped (the multi-threaded loop of
    :mod:`granular.engine.parallel` indexes the buffer by candidate row and marks the rows that do not touch).

    With a ``shear`` (a Lees-Edwards box, :func:`shear_array`) the buffer has :data:`N_RECORD` + 1 columns, the
    last the pair's :math:`k_y`: side *j*'s image moves :math:`-k_y\dot\gamma L_y` faster along x, which enters
    the relative velocity, and the sliding images do the work :math:`F_x\,(-k_y\dot\gamma L_y)` through the
    force :math:`F_x` on side *i* (booked under the walls', as :func:`granular.ledger.set_powers` does).
    """
    pn = 0.0
    pt = 0.0
    pw = 0.0
    pr = 0.0
    for c in range(nc):
        bi = cbi[c]
        if bi < 0:                                  # (a row without contact: the threaded loop's row-indexed buffer)
            continue
        bj = cbj[c]
        nx = cb[c, 0]
        ny = cb[c, 1]
        wx, wy, oi = _side_i_velocity(v, bi, cb, c)
        if bj >= 0:
            ujx, ujy, oj, dpw = _site_j_velocity(v, bj, cb, c, shear)
            if shear is not None:
                pw += dpw
        else:
            ujx, ujy, oj, dpw = _wall_j_velocity(WK, -1 - bj, cb, c)
            pw += dpw
        wx -= ujx
        wy -= ujy
        pn += cb[c, 6] * (wx * nx + wy * ny)
        pt += cb[c, 7] * (-wx * ny + wy * nx)
        if roll is not None:
            pr += cb[c, 11] * (oi - oj)
    out[0] = _gravity_power(v, weight)
    out[1] = pw
    out[2] = pn
    out[3] = pt
    out[4] = pr


@njit(cache=True, inline="always")
def accelerate_body(b, F, inv, grav, a, v, h, kick):
    """Body ``b``'s acceleration ``a = F / m + g`` (``inv`` holds 1/m, 1/m, 1/I; ``grav`` g, zero on a fixed body),
    then (``kick``) velocity Verlet's half kick ``v += a h``. Scalars, no inner loop over the components,
    so that the loops around it vectorise; the one copy of this arithmetic, inlined by :func:`_accelerate`
    and by the threaded :func:`granular.engine.parallel.accelerate_all` and ``_close_and_open``."""
    a0 = F[b, 0] * inv[b, 0]
    a1 = F[b, 1] * inv[b, 1]
    a2 = F[b, 2] * inv[b, 2]
    a0 = a0 + grav[b, 0]
    a1 = a1 + grav[b, 1]
    a[b, 0] = a0
    a[b, 1] = a1
    a[b, 2] = a2
    if kick:
        v[b, 0] += a0 * h
        v[b, 1] += a1 * h
        v[b, 2] += a2 * h


@njit(cache=True)
def _accelerate(F, inv, grav, a, v, h, kick):
    """:func:`accelerate_body` for every body (:func:`granular.engine.parallel.accelerate_all` is the same loop on threads)."""
    for b in range(F.shape[0]):
        accelerate_body(b, F, inv, grav, a, v, h, kick)


@njit(cache=True)
def _enter(q3, v3, a3, R3):
    """The drivers' body-major working copies ``(q, v, a, R, RP)`` of ``q3, v3, a3`` (3, n_bodies) and Gear's ``R3``.

    ``q, v, a`` are (n_bodies, 3): one cache line holds a body's x, y, theta (the contact loop gathers
    bodies in the order of its contacts); ``R`` and ``RP`` (K, 3 n_bodies) Gear's history and the
    predicted one, by dof ``3 b + r`` (whole rows: the loops over dofs vectorise).
    """
    nb = q3.shape[1]
    q = np.empty((nb, 3))
    v = np.empty((nb, 3))
    a = np.empty((nb, 3))
    for b in range(nb):
        for r in range(3):
            q[b, r] = q3[r, b]
            v[b, r] = v3[r, b]
            a[b, r] = a3[r, b]
    nk = R3.shape[0]
    nd = 3 * nb
    R = np.empty((nk, nd))
    RP = np.empty((nk, nd))
    for kk in range(nk):
        for b in range(nb):
            for r in range(3):
                R[kk, 3 * b + r] = R3[kk, r, b]
    return q, v, a, R, RP


@njit(cache=True)
def _leave(q, v, a, R, q3, v3, a3, R3):
    """Copy the drivers' working arrays back into the caller's ``q3, v3, a3, R3`` (the inverse of :func:`_enter`)."""
    nb = q.shape[0]
    for b in range(nb):
        for r in range(3):
            q3[r, b] = q[b, r]
            v3[r, b] = v[b, r]
            a3[r, b] = a[b, r]
    for kk in range(R.shape[0]):
        for b in range(nb):
            for r in range(3):
                R3[kk, r, b] = R[kk, 3 * b + r]


@njit(cache=True)
def _gear_start(R, qf, vf, af, dt, c2):
    r"""Gear's start from ``q, v, a`` (by dof): :math:`r_0 = q`, :math:`r_1 = v\,\Delta t`, :math:`r_2 = a\,\Delta t^2/2`, the rest 0."""
    nk = R.shape[0]
    nd = R.shape[1]
    for d in range(nd):
        R[0, d] = qf[d]
        R[1, d] = vf[d] * dt
        R[2, d] = af[d] * c2
    for kk in range(3, nk):
        for d in range(nd):
            R[kk, d] = 0.0


@njit(cache=True)
def _ledger_buffers(cb, cbi, cbj, rows):
    """The ledger's contact buffer ``(cb, cbi, cbj)`` with room for ``rows`` contacts (new arrays if it has less)."""
    if cb.shape[0] >= rows:
        return cb, cbi, cbj
    return np.empty((rows, cb.shape[1])), np.empty(rows, np.int64), np.empty(rows, np.int64)


@njit(cache=True)
def _book(pw, prev, integ, half):
    """The ledger's trapezoidal rule: ``integ += half (prev + pw)``, then ``prev = pw`` (a NaN ``prev``: books just opened)."""
    if math.isnan(prev[0]):                     # the books were (re)opened: no earlier powers
        prev[:] = pw
    for c in range(5):
        integ[c] += half * (prev[c] + pw[c])
        prev[c] = pw[c]


@njit(cache=True)
def _check(q, v, overlap_acc, max_overlap, ledger, kin, integ, runaway):
    """The divergence check of a check step: :data:`DONE` (and the pending overlap folded into the peak), or the failure."""
    nb = q.shape[0]
    ok = True
    for b in range(nb):
        for r in range(3):
            if not (math.isfinite(q[b, r]) and math.isfinite(v[b, r])):
                ok = False
    if not ok:
        return NON_FINITE
    if overlap_acc[0] > max_overlap:
        return OVERLAP
    if ledger:
        ke = 0.0
        for b in range(nb):
            ke += 0.5 * (kin[b, 0] * (v[b, 0] * v[b, 0] + v[b, 1] * v[b, 1]) + kin[b, 1] * v[b, 2] * v[b, 2])
        inflow = abs(runaway[0]) + max(integ[0], 0.0) + max(integ[1], 0.0) + max(runaway[1], 0.0)
        if ke - runaway[0] > runaway[2] * inflow + 1e-300:
            return RUNAWAY
    overlap_acc[1] = max(overlap_acc[1], overlap_acc[0])
    overlap_acc[0] = 0.0
    return DONE


#: public name of :func:`_closest`, the closest point of the segment ``A + s E`` (``s`` in [0, 1]) to a point
closest_point = _closest


#: the disk cache of this module's compiled functions, keyed by the sources of the modules they call too
#: (:mod:`granular.engine.numba_cache`: else an edit there would leave stale machine code here)
_CACHE_KEYS = key_caches(globals())

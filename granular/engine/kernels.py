r"""Numba kernels of the compiled engine: neighbour build, the fused contact loop, velocity Verlet.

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

The laws are a small table of *slots*: ``lc`` (n_slots,) int64 holds each slot's law code and
``lp`` (n_slots, :data:`N_LAW_PARAMS`) float64 its parameters, ``lp[s, :7] = p0..p6`` of the law
and ``lp[s, 7:10] = [rolling, mu_r, eta]`` (a :class:`~granular.RollingResistance` around it:
``rolling`` 1.0 or 0.0, the coefficient :math:`\mu_r` and the viscosity :math:`\eta`):

* ``LAW_GALLAS_SOKOLOWSKI = 0``: ``p = [Y, gamma, gamma_s, mu, limit_damping, has_tangential, 0]``;
* ``LAW_LINEAR = 1``: ``p = [k_n, gamma_n, k_t, gamma_t, mu, limit_damping, has_tangential]``;
* ``LAW_HERTZ_MINDLIN = 2``: the same ``p`` as the linear law, with the Hertz-Mindlin forces
  (memory: the tangential spring force and the contact size at the last step);
* ``LAW_USER = 3``: a :class:`~granular.contact_laws.ScalarLaw`; ``p`` is its ``parameters()``
  (padded with zeros) and the loop calls ``ulaw``, the law's kernel compiled as a C callback
  (:data:`USER_LAW_SIGNATURE`; one user law class per scene). ``ulaw`` is None for scenes without
  one, and Numba compiles that case without the call (the built-in loop is unchanged).

With one law (``tab`` is None) every contact uses slot 0. With a :class:`~granular.MaterialTable`,
``tab`` (n_materials, n_materials) int64 gives the slot of each pair of (dense) material indices,
``smat`` (n_sites,) the material index of each site and ``wmat`` (n_walls,) that of each wall; Numba
compiles the two cases separately (the ``tab is None`` branches are pruned), so the one-law loop
keeps its loop-invariant parameters; in the same way the rolling couple is compiled in only when
some slot has rolling resistance (``roll`` not None).

The integrators of :func:`run_steps` (``method``): ``INTEG_VELOCITY_VERLET = 0``,
``INTEG_SYMPLECTIC_EULER = 1``, ``INTEG_EXPLICIT_EULER = 2`` and ``INTEG_GEAR = 3`` (Gear's
predictor-corrector of order ``K - 1`` on the scaled derivatives ``R`` (K, 3, n_bodies)), each the
same arithmetic as its class in :mod:`granular.integrators`.

The neighbour list is one CSR table by site (``start`` of length ``n_sites + 1``, partners ``J``,
memory ``H`` of shape ``(k, capacity)``): a partner is another site ``j > i``, a rough-wall sphere
(``n_sites + element``) or a flat wall (``n_sites + n_elements + wall``), sorted (see
:func:`build_lists`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

#: the C signature of a user law's compiled kernel: ``(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1,
#: dt, p0, ..., p6, out)``, writing ``out[0:5] = fn, fn_diss, ft, h0_new, h1_new``
USER_LAW_SIGNATURE = types.void(*([types.float64] * 5), types.boolean, *([types.float64] * 11),
                                types.CPointer(types.float64))

LAW_GALLAS_SOKOLOWSKI = 0
LAW_LINEAR = 1
LAW_HERTZ_MINDLIN = 2
#: a user's :class:`~granular.contact_laws.ScalarLaw`: its kernel, compiled as a C callback ``ulaw``
LAW_USER = 3
#: columns of a law slot in ``lp``: the law's p0..p6, then rolling flag, mu_r, eta
N_LAW_PARAMS = 10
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

#: status codes returned by :func:`run_steps`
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


@njit(cache=True)
def place_sites(q, sb, off, rigid, x, z0):
    """:func:`site_positions` and, in the same pass, the largest squared displacement of a site since ``z0`` (its
    centre at the last neighbour build), which the drivers' skin check takes."""
    worst = 0.0
    for s in range(sb.shape[0]):
        place_site(q, sb[s], s, off, rigid, x)
        ddx = x[s, 0] - z0[s, 0]
        ddy = x[s, 1] - z0[s, 1]
        worst = max(worst, ddx * ddx + ddy * ddy)
    return worst


@njit(cache=True)
def _grid(p, n, cell, max_cells):
    """A counting-sort cell grid of the ``n`` points ``p`` (n, 2): (x0, y0, cell, nx, ny, cell_start, items)."""
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    for a in range(n):
        x0 = min(x0, p[a, 0])
        y0 = min(y0, p[a, 1])
        x1 = max(x1, p[a, 0])
        y1 = max(y1, p[a, 1])
    if n == 0:
        x0 = y0 = 0.0
        x1 = y1 = 0.0
    while True:
        nx = int((x1 - x0) / cell) + 1
        ny = int((y1 - y0) / cell) + 1
        if nx * ny <= max_cells:
            break
        cell *= 2.0
    counts = np.zeros(nx * ny + 1, np.int64)
    cid = np.empty(n, np.int32)            # (a cell index: below 4 n + 64 cells)
    for a in range(n):
        cx = int((p[a, 0] - x0) / cell)
        cy = int((p[a, 1] - y0) / cell)
        cx = min(max(cx, 0), nx - 1)
        cy = min(max(cy, 0), ny - 1)
        c = cy * nx + cx
        cid[a] = c
        counts[c + 1] += 1
    for c in range(nx * ny):
        counts[c + 1] += counts[c]
    fill = counts[:-1].copy()
    items = np.empty(n, np.int64)
    for a in range(n):                     # ascending point order within each cell
        c = cid[a]
        items[fill[c]] = a
        fill[c] += 1
    return x0, y0, cell, nx, ny, counts, items


@njit(cache=True, inline="always")
def _isort(buf, m):
    """Insertion sort of ``buf[:m]`` (the few candidates of one site)."""
    for a in range(1, m):
        val = buf[a]
        b = a - 1
        while b >= 0 and buf[b] > val:
            buf[b + 1] = buf[b]
            b -= 1
        buf[b + 1] = val


@njit(cache=True, inline="always")
def _append(out_j, out_h, old_start, old_j, old_h, i, buf, m, pos):
    """Append the sorted candidates ``buf[:m]`` of site ``i`` at ``pos``, carrying memory from the old list."""
    k = out_h.shape[0]
    if pos + m > out_j.shape[0]:               # grow (by half)
        cap = max(out_j.shape[0] + out_j.shape[0] // 2, pos + m + 16)
        nj = np.empty(cap, np.int32)
        nj[:pos] = out_j[:pos]
        nh = np.zeros((k, cap))
        nh[:, :pos] = out_h[:, :pos]
        out_j, out_h = nj, nh
    o = old_start[i] if i < old_start.shape[0] - 1 else 0
    oe = old_start[i + 1] if i < old_start.shape[0] - 1 else 0
    for a in range(m):
        j = buf[a]
        out_j[pos + a] = j
        while o < oe and old_j[o] < j:         # both sorted: a merge walk
            o += 1
        found = o < oe and old_j[o] == j
        for r in range(k):
            out_h[r, pos + a] = old_h[r, o] if found else 0.0
    return out_j, out_h


@njit(cache=True)
def list_capacity(rows):
    """The capacity :func:`build_lists` gives a list that had ``rows`` rows: ``rows + rows // 8 + 64``.

    >>> int(list_capacity(800))
    964
    """
    return rows + rows // 8 + 64


@njit(cache=True)
def build_lists(x, rad, sb, fixed, any_fixed, skin, E, er, fA, fE, old_start, old_j, old_h):
    """Rebuild the candidate list (gap below ``skin``), memory carried over by pair.

    One CSR table by site: ``start`` (n_sites + 1), partners ``J`` and memory ``H`` (k, capacity).
    A partner index ``j`` is a site (``j < n_sites``, and then ``j > i``), a rough-wall sphere
    (``n_sites + element``) or a flat wall (``n_sites + n_elements + wall``); each site's partners
    are sorted, so sites come first, then spheres, then flat walls. Site pairs of one body and
    pairs of two fixed bodies are left out. Returns ``(start, J, H)``: ``start`` int64, ``J`` int32
    (a partner index is below ``n_sites + n_elements + n_flat_walls``, far below :math:`2^{31}` for
    any scene that fits in memory; 4 bytes a row less for the contact loop to stream), ``H`` float64.

    Memory: ``J`` and ``H`` are allocated with :func:`list_capacity` of the old list's length (its
    length plus an eighth plus 64 rows), or the old capacity again while that is at most an eighth
    above (equal sizes let the allocator reuse the freed block); with no old rows, the length of
    ``old_j`` if it has one (a capacity hint: the engine passes its last list's ``J`` with an empty
    ``old_start`` after a re-sort), else 4 rows per site; they grow by half when short. So they hold ``start[-1]`` rows and
    some spare (the rows past ``start[-1]`` are never read); the scratch ``buf`` of one site's
    candidates holds at most 9 cells of each grid.
    """
    ns = x.shape[0]
    ne = E.shape[0]
    nf = fA.shape[0]
    k = old_h.shape[0]
    rmax = 0.0
    for s in range(ns):
        rmax = max(rmax, rad[s])
    ermax = 0.0
    for e in range(ne):
        ermax = max(ermax, er[e])
    # a grid of the sites (side 2 r_max + skin) and one of the wall spheres (side r_max + er_max + skin)
    x0, y0, cell, nx, ny, cstart, items = _grid(x, ns, 2.0 * rmax + skin, 4 * ns + 64)
    ex0, ey0, ecell, enx, eny, estart, eitems = _grid(E, ne, rmax + ermax + skin, 4 * ne + 64)
    most = 0                                  # one site's candidates: at most 9 cells of each grid, the flat walls
    for c in range(nx * ny):
        most = max(most, cstart[c + 1] - cstart[c])
    emost = 0
    for c in range(enx * eny):
        emost = max(emost, estart[c + 1] - estart[c])
    buf = np.empty(min(9 * most + 9 * emost, ns + ne) + nf + 1, np.int64)
    start = np.zeros(ns + 1, np.int64)
    # capacity: the last list's length and an eighth (the candidates change little between builds), or the
    # last capacity while that is at most an eighth above (the same size again: the allocator reuses the
    # block just freed instead of growing the heap); 4 per site without a last list; grows by half when short
    n_old = old_start[ns] if old_start.shape[0] == ns + 1 else 0
    if n_old > 0:
        cap = list_capacity(n_old)
        if cap <= old_j.shape[0] <= cap + cap // 8:
            cap = old_j.shape[0]
    elif old_j.shape[0] > 0:                  # no old rows but an old J: its length is the capacity to use
        cap = old_j.shape[0]
    else:
        cap = 4 * ns
    out_j = np.empty(max(cap, 16), np.int32)     # (32-bit partners: 4 bytes a row less to stream)
    out_h = np.zeros((k, out_j.shape[0]))
    pos = 0
    for i in range(ns):
        xi = x[i, 0]
        yi = x[i, 1]
        ri = rad[i]
        bi = sb[i]
        m = 0
        for kind in range(2):                         # 0: the other sites; 1: the wall spheres
            if kind == 0:
                P, R, gx0, gy0, gc, gnx, gny, gstart, gitems, off = x, rad, x0, y0, cell, nx, ny, cstart, items, 0
            else:
                P, R, gx0, gy0, gc, gnx, gny, gstart, gitems, off = E, er, ex0, ey0, ecell, enx, eny, estart, eitems, ns
            if P.shape[0] == 0:
                continue
            m0 = m
            cx = int(math.floor((xi - gx0) / gc))
            cy = int(math.floor((yi - gy0) / gc))
            for gy in range(max(cy - 1, 0), min(cy + 2, gny)):
                for gx in range(max(cx - 1, 0), min(cx + 2, gnx)):
                    c = gy * gnx + gx
                    for a in range(gstart[c], gstart[c + 1]):
                        j = gitems[a]
                        if kind == 0:                 # each pair once, not within a body, not two fixed bodies
                            if j <= i:
                                continue
                            bj = sb[j]
                            if bj == bi or (any_fixed and fixed[bi] and fixed[bj]):
                                continue
                        dx = P[j, 0] - xi
                        dy = P[j, 1] - yi
                        lim = ri + R[j] + skin
                        if dx * dx + dy * dy < lim * lim:
                            buf[m] = j + off
                            m += 1
            _isort(buf[m0:], m - m0)
        for w in range(nf):                           # flat walls: the closest point of the segment
            qx, qy = _closest(xi, yi, fA[w, 0], fA[w, 1], fE[w, 0], fE[w, 1])
            dx = qx - xi
            dy = qy - yi
            if math.sqrt(dx * dx + dy * dy) < ri + skin:
                buf[m] = ns + ne + w
                m += 1
        out_j, out_h = _append(out_j, out_h, old_start, old_j, old_h, i, buf, m, pos)
        pos += m
        start[i + 1] = pos
    return start, out_j, out_h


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


@njit(cache=True, inline="always", fastmath=_FAST)
def _rstar(ri, rphys):
    """The effective radius :math:`R^* = r_i r_j / (r_i + r_j)`, :math:`r_i` at a flat wall (``rphys`` infinite):
    computed only where a law or the rolling couple needs it (a division the linear laws skip)."""
    return ri if rphys == np.inf else ri * rphys / (ri + rphys)


@njit(cache=True, inline="always", fastmath=_FAST)
def _law(law, p0, p1, p2, p3, p4, p5, p6, overlap, vn, vt, mi, mj, wall, ri, rphys, h0, h1, dt):
    """One contact's ``(f_n, f_n^diss, f_t, memory 0, memory 1)`` for the built-in laws; ``p0..p6`` is ``lp``.

    ``ri, rphys`` are the two radii (``rphys`` infinite at a flat wall), of which Hertz takes the
    effective radius :func:`_rstar`; ``h0, h1`` are the contact's memory. Scalars only (no
    arrays), so that the call costs nothing once inlined.
    """
    if law == LAW_HERTZ_MINDLIN:
        meff = mi if wall else mi * mj / (mi + mj)
        sz = math.sqrt(_rstar(ri, rphys) * max(overlap, 0.0))   # contact size sqrt(R* delta)
        fn = sz * (p0 * overlap + p1 * meff * vn)
        if p5 != 0.0:
            fn = max(fn, 0.0)
        fd = fn - sz * p0 * overlap
        if p6 == 0.0:
            return fn, fd, 0.0, 0.0, 0.0
        spring = h0
        if h1 > 0.0 and sz < h1:                               # unloading: the spring shrinks with the contact
            spring = spring * sz / h1
        spring = spring - p2 * sz * vt * dt
        damp = p3 * sz * meff * vt
        ft = spring - damp
        cap = p4 * max(fn, 0.0)
        if abs(ft) > cap:
            ft = np.sign(ft) * cap
            spring = ft + damp
        return fn, fd, ft, spring, sz
    if law == LAW_GALLAS_SOKOLOWSKI:
        m = mi if wall else 2.0 / (1.0 / mi + 1.0 / mj)        # pair_mass: harmonic mean, m_i at a wall
        fn = m * (p0 * overlap + p1 * vn)
        if p4 != 0.0:
            fn = max(fn, 0.0)
        fd = fn - m * p0 * overlap
        ft = 0.0
        if p5 != 0.0:
            visc = p2 * m * abs(vt)
            cap = p3 * abs(fn)
            ft = -np.sign(vt) * min(visc, cap)
        return fn, fd, ft, 0.0, 0.0
    # linear spring-dashpot with a Coulomb-limited tangential spring (Cundall-Strack)
    meff = mi if wall else mi * mj / (mi + mj)
    fn = meff * vn * p1 + p0 * overlap
    if p5 != 0.0:
        fn = max(fn, 0.0)
    fd = fn - p0 * overlap
    ft = 0.0
    xi = 0.0
    if p6 != 0.0:
        xi = h0 + vt * dt
        drag = meff * vt * p3
        ft = xi * -p2 - drag
        cap = max(fn, 0.0) * p4
        if abs(ft) > cap:
            ft = math.copysign(cap, ft)
            xi = -(ft + drag) / p2
    return fn, fd, ft, xi, 0.0


@njit(cache=True, inline="always")
def _slot(tab, smat, wmat, i, j, ns, wall, wall_id):
    """The law slot of the contact of site ``i`` with partner ``j`` (a site, or wall ``wall_id``): ``tab[m_i, m_j]``."""
    mj = wmat[wall_id] if wall else smat[j]
    return tab[smat[i], mj]


@njit(cache=True, fastmath=_FAST)
def forces(q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK, lc, lp, smat, wmat, tab,
           roll, ulaw, dt, F, record, cb, cbi, cbj):
    r"""All contact forces into ``F`` (n_bodies, 3), new memory into ``Hn``.

    ``Hn`` may be ``H`` itself, and the drivers pass it so (the memory updated in place): a row
    reads its memory ``H[:, row]`` before it writes ``Hn[:, row]``, and no other row reads it.

    Rows are visited site by site, each site's partners in the order of :func:`build_lists`
    (sites, wall spheres, flat walls), so the sums are in a fixed order whatever the candidate
    list holds: results do not depend on when it was rebuilt. A wall is a pseudo-body of infinite
    mass moving with the kinematics ``WK`` of :func:`place_walls`. The law of a contact is slot 0
    of ``lc, lp`` when ``tab`` is None, else slot ``tab[smat[i], m_j]`` (``m_j = smat[j]`` for a
    site, ``wmat[w]`` for wall ``w``; see the module docstring). A slot with rolling resistance
    adds the couple

    .. math:: \tau_i = -\operatorname{sign}(\omega_i-\omega_j)\,\min(\eta|\omega_i-\omega_j|,\ \mu_r R^*|f_n|),
              \qquad \tau_j = -\tau_i

    (:class:`~granular.RollingResistance`; :math:`\omega_j` a wall's spin, :math:`R^* = r_i` at a
    flat wall). ``roll`` is None when no slot has rolling resistance (then Numba prunes the couple
    from the loop, which stays exactly the one-law loop without it), else any array (``lp``). With ``record`` (the energy ledger is on), each touching contact is recorded in
    the contact buffer ``cb`` (n, :data:`N_RECORD`): normal, both branch vectors, dashpot force,
    friction force, contact point, normal force and rolling torque; ``cbj`` is the partner body, or
    ``-1 - w`` for wall ``w``. Returns ``(n_contacts, largest overlap / smaller radius)``.

    One loop body serves every kind of partner (its point, radius and body differ); it is
    written with scalars only, so that no array changes hands inside the loop.
    """
    F[:] = 0.0
    return _rows(0, sb.shape[0], q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK, lc, lp,
                 smat, wmat, tab, roll, ulaw, dt, F, record, cb, cbi, cbj, None, None, None, np.zeros(5))


@njit(cache=True, fastmath=_FAST)
def _rows(i0, i1, q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK, lc, lp, smat, wmat,
          tab, roll, ulaw, dt, F, record, cb, cbi, cbj, SF, DI, DJ, uo):
    r"""The contact loop of :func:`forces` over the sites ``i0 <= i < i1`` and their rows, in ascending order: adds into ``F``.

    The arguments from ``q`` to ``cbj`` are those of :func:`forces`; ``uo`` (5,) takes a user law's
    results. With ``DI`` None (the serial loop) a row's contributions go into its bodies' rows of
    ``F``, ``bi = sb[i]`` and ``bj = sb[j]``, and the ledger's buffer is filled contact by contact.
    The multi-threaded loop (:func:`granular.engine.parallel.forces`, one range of sites per thread)
    passes *destination* rows instead: the row's *i* side goes into ``F[DI[row]]`` and its *j* side
    into ``F[DJ[row]]``, which is the body's own row, or, for a body that another thread's rows also
    touch, a slot of that row alone below the bodies (the seam pass sums the slots afterwards); the
    ledger's buffer is then indexed by row (``cbi[row] = -1`` for a row that does not touch). The
    arithmetic is the same in both cases, only the index differs (a site's byte ``SF[i]`` says
    which sides of its rows have destinations). Numba compiles the two cases apart (``DI is None``
    is pruned). Returns ``(n_contacts, largest overlap / smaller radius)``.
    """
    ns = sb.shape[0]
    ne = E.shape[0]
    k = H.shape[0]
    law = lc[0]                                       # (one law: loop-invariant; a table: per contact)
    p0, p1, p2, p3, p4, p5, p6 = lp[0, 0], lp[0, 1], lp[0, 2], lp[0, 3], lp[0, 4], lp[0, 5], lp[0, 6]
    p7, p8, p9 = lp[0, 7], lp[0, 8], lp[0, 9]
    nc = 0
    worst = 0.0
    for i in range(max(i0, 0), i1):
        # (indices that cannot be negative, and say so with max(., 0): Numba then drops its negative-index
        # wraparound from every array access that uses them; all the tables hold non-negative indices)
        bi = max(sb[i], 0)
        ri = rad[i]
        xi = x[i, 0]
        yi = x[i, 1]
        sf = 0
        if SF is not None:
            sf = SF[i]
        for row in range(max(start[i], 0), start[i + 1]):
            # ---- the partner: another site, a wall sphere, or the closest point of a flat wall
            j = max(J[row], 0)
            nfx, nfy = 1.0, 0.0                      # normal for coincident centres
            bj = -1
            wall_id = 0
            if j < ns:
                pjx, pjy, rj, rphys = x[j, 0], x[j, 1], rad[j], rad[j]
                bj = max(sb[j], 0)
            elif j < ns + ne:
                e = j - ns
                pjx, pjy, rj, rphys = E[e, 0], E[e, 1], er[e], er[e]
                wall_id = max(e_wall[e], 0)
            else:
                w = j - ns - ne
                exx, eyy = fE[w, 0], fE[w, 1]
                pjx, pjy = _closest(xi, yi, fA[w, 0], fA[w, 1], exx, eyy)
                rj, rphys = 0.0, np.inf
                L = math.sqrt(exx * exx + eyy * eyy)
                nfx, nfy = eyy / L, -exx / L
                wall_id = max(f_wall[w], 0)
            dx = pjx - xi
            dy = pjy - yi
            rsum = ri + rj
            d2 = dx * dx + dy * dy
            touching = d2 < rsum * rsum               # (no square root for the rows that do not touch)
            d = 0.0
            if touching:
                d = math.sqrt(d2)
                touching = d < rsum
            if not touching:                          # no memory for a row that does not touch
                for r in range(k):
                    Hn[r, row] = 0.0
                if SF is not None and record:         # (the threaded loop's row-indexed buffer)
                    cbi[row] = -1
                continue
            # ---- geometry and kinematics at the contact point
            overlap = rsum - d
            if d > 0.0:
                inv = 1.0 / d
                nx = dx * inv
                ny = dy * inv
            else:
                nx = nfx
                ny = nfy
            li = ri - 0.5 * overlap
            pcx = xi + li * nx
            pcy = yi + li * ny
            aix = pcx - q[bi, 0]
            aiy = pcy - q[bi, 1]
            oi = v[bi, 2]
            wx = v[bi, 0] - oi * aiy
            wy = v[bi, 1] + oi * aix
            mi = mass[bi]
            wall = bj < 0
            if wall:                                  # the wall's material velocity at the contact point
                ajx = pcx - WK[wall_id, 0]
                ajy = pcy - WK[wall_id, 1]
                om_j = WK[wall_id, 2]
                wx -= WK[wall_id, 3] - om_j * ajy
                wy -= WK[wall_id, 4] + om_j * ajx
                mj = np.inf
            else:
                ajx = pcx - q[bj, 0]
                ajy = pcy - q[bj, 1]
                om_j = v[bj, 2]
                wx -= v[bj, 0] - om_j * ajy
                wy -= v[bj, 1] + om_j * ajx
                mj = mass[bj]
            vn = wx * nx + wy * ny
            vt = -wx * ny + wy * nx
            # ---- the law (a table: this pair's slot), and its memory
            if tab is not None:
                sl = _slot(tab, smat, wmat, i, j, ns, wall, wall_id)
                law = lc[sl]
                p0, p1, p2, p3, p4, p5, p6 = lp[sl, 0], lp[sl, 1], lp[sl, 2], lp[sl, 3], lp[sl, 4], lp[sl, 5], \
                    lp[sl, 6]
                p7, p8, p9 = lp[sl, 7], lp[sl, 8], lp[sl, 9]
            h0 = H[0, row] if k > 0 else 0.0
            h1 = H[1, row] if k > 1 else 0.0
            if ulaw is not None and law == LAW_USER:     # a user's ScalarLaw: its compiled kernel
                ulaw(overlap, vn, vt, mi, mj, wall, _rstar(ri, rphys), h0, h1, dt, p0, p1, p2, p3, p4, p5, p6,
                     uo.ctypes)
                fn, fd, ft, m0, m1 = uo[0], uo[1], uo[2], uo[3], uo[4]
            else:
                fn, fd, ft, m0, m1 = _law(law, p0, p1, p2, p3, p4, p5, p6, overlap, vn, vt, mi, mj, wall, ri, rphys,
                                          h0, h1, dt)
            if k > 0:
                Hn[0, row] = m0
            if k > 1:
                Hn[1, row] = m1
            tau = 0.0
            if roll is not None:
                if p7 != 0.0:                         # rolling resistance: a couple
                    wr = oi - om_j
                    tau = -np.sign(wr) * min(p9 * abs(wr), p8 * _rstar(ri, rphys) * abs(fn))
            # ---- force -f_n n + f_t t on i at the contact point, its negative on j
            fx = -fn * nx - ft * ny
            fy = -fn * ny + ft * nx
            di = bi                                   # (the threaded loop: the destination rows)
            dj = bj
            if SF is not None:
                if (sf & 1) != 0:
                    di = max(DI[row], 0)
                if (sf & 2) != 0:
                    dj = max(DJ[row], 0)
            F[di, 0] += fx
            F[di, 1] += fy
            F[di, 2] += (aix * fy - aiy * fx) + tau
            if not wall:
                F[dj, 0] -= fx
                F[dj, 1] -= fy
                F[dj, 2] -= (ajx * fy - ajy * fx) + tau
            if record:
                c = nc if SF is None else row
                cbi[c] = bi
                cbj[c] = -1 - wall_id if wall else bj
                cb[c, 0] = nx
                cb[c, 1] = ny
                cb[c, 2] = aix
                cb[c, 3] = aiy
                cb[c, 4] = ajx
                cb[c, 5] = ajy
                cb[c, 6] = fd
                cb[c, 7] = ft
                cb[c, 8] = pcx
                cb[c, 9] = pcy
                cb[c, 10] = fn
                if roll is not None:
                    cb[c, 11] = tau
            nc += 1
            rmin = min(ri, rphys)
            if overlap > worst * rmin:                # (the division only for a new largest relative overlap)
                worst = max(worst, overlap / rmin)
    return nc, worst


@njit(cache=True)
def powers(v, weight, cb, cbi, cbj, nc, WK, roll, out):
    r"""Ledger powers at the end of a step into ``out`` (5,): gravity, walls, normal dashpot, friction, rolling.

    The contact geometry and forces are the step's last evaluation (``cb``); the relative
    velocities at the contact points are taken with the full-step velocities ``v`` (and the walls'
    kinematics ``WK`` at the evaluation time); a wall does the work :math:`\mathbf F\cdot\mathbf v_{wall}`
    through the force :math:`\mathbf F` on the grain, and a rolling couple the power
    :math:`\tau_i(\omega_i - \omega_j)` (only when ``roll`` is not None, as in :func:`forces`; the
    buffer then has :data:`N_RECORD` columns, else one fewer). The first ``nc`` entries are read; an entry
    with ``cbi < 0`` is not a contact and is skipped (the multi-threaded loop of
    :mod:`granular.engine.parallel` indexes the buffer by candidate row and marks the rows that do not touch).
    """
    nb = v.shape[0]
    wg = 0.0
    for b in range(nb):
        wg += weight[b, 0] * v[b, 0] + weight[b, 1] * v[b, 1]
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
        oi = v[bi, 2]
        wx = v[bi, 0] - oi * cb[c, 3]
        wy = v[bi, 1] + oi * cb[c, 2]
        if bj >= 0:
            oj = v[bj, 2]
            wx -= v[bj, 0] - oj * cb[c, 5]
            wy -= v[bj, 1] + oj * cb[c, 4]
        else:
            w = -1 - bj
            oj = WK[w, 2]
            uwx = WK[w, 3] - oj * (cb[c, 9] - WK[w, 1])
            uwy = WK[w, 4] + oj * (cb[c, 8] - WK[w, 0])
            wx -= uwx
            wy -= uwy
            fn = cb[c, 10]
            ft = cb[c, 7]
            pw += (-fn * nx - ft * ny) * uwx + (-fn * ny + ft * nx) * uwy
        pn += cb[c, 6] * (wx * nx + wy * ny)
        pt += cb[c, 7] * (-wx * ny + wy * nx)
        if roll is not None:
            pr += cb[c, 11] * (oi - oj)
    out[0] = wg
    out[1] = pw
    out[2] = pn
    out[3] = pt
    out[4] = pr


@njit(cache=True, inline="always")
def accelerate_body(b, F, inv, grav, a, v, h, kick):
    """Body ``b``'s acceleration ``a = F / m + g`` (``inv`` holds 1/m, 1/m, 1/I; ``grav`` g, zero on a fixed body),
    then (``kick``) velocity Verlet's half kick ``v += a h``. Scalars, no inner loop over the components,
    so that the loops around it vectorise; the one copy of this arithmetic, inlined by :func:`_accelerate`
    and by the threaded :func:`granular.engine.parallel._accelerate` and ``_close_and_open``."""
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
    """:func:`accelerate_body` for every body (:func:`granular.engine.parallel._accelerate` is the same loop on threads)."""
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


@njit(cache=True)
def run_steps(n_steps, dt, t, step, check_every, end_is_last, method, q3, v3, a3, a_valid, R3, r_valid, binom, gc,
              inv, grav, weight, kin,
              sb, off, rigid, rad, fixed, any_fixed, skin, x, z0, mass,
              start, J, H,
              C0, e_wall, E, er, fS, fD, f_wall, fA, fE, M, reach, moving, WK, t_build,
              lc, lp, smat, wmat, tab, roll, ulaw, ledger, integ, prev, runaway, max_overlap, overlap_acc, counters):
    r"""Advance ``n_steps`` time steps of the integrator ``method`` in place; stop early at a failed divergence check.

    ``q3, v3, a3`` (3, n_bodies) are the simulation's body coordinates, velocities and the
    acceleration (velocity Verlet's cache, valid if ``a_valid``; on return the last evaluated
    acceleration); ``R3`` (K, 3, n_bodies) is Gear's history of scaled derivatives
    :math:`r_k = \Delta t^k q^{(k)}/k!` (valid if ``r_valid``; ``K = 0`` for the other methods),
    ``binom`` (K, K) the Pascal matrix ``binom[j, k] = C(k, j)`` and ``gc`` (K,) Gear's corrector
    coefficients. They are copied into body-major ``(n_bodies, 3)`` arrays for the loop (one cache
    line holds a body's x, y, theta: the contact loop gathers bodies in the order of its contacts)
    and copied back at the end. One step of each method, with :math:`a(q, v, t)` one evaluation
    of :func:`forces` (plus gravity) at the evaluation point:

    * velocity Verlet: :math:`v \mathrel{+}= a\,\Delta t/2;\ q \mathrel{+}= v\,\Delta t;\ t \mathrel{+}= \Delta t;\
      a = a(q, v, t);\ v \mathrel{+}= a\,\Delta t/2` (the first step evaluates :math:`a(q, v, t)` first);
    * symplectic Euler: :math:`a = a(q, v, t);\ v \mathrel{+}= a\,\Delta t;\ q \mathrel{+}= v\,\Delta t`;
    * explicit Euler: :math:`a = a(q, v, t);\ q \mathrel{+}= v_{old}\,\Delta t;\ v \mathrel{+}= a\,\Delta t`;
    * Gear: predict :math:`r^p_j = \sum_{k\ge j} C(k, j)\,r_k`, evaluate
      :math:`a = a(r^p_0, r^p_1/\Delta t, t + \Delta t)`, correct :math:`r_k = r^p_k + c_k(a\,\Delta t^2/2 - r^p_2)`,
      :math:`q = r_0`, :math:`v = r_1/\Delta t` (a start sets :math:`r_0 = q`, :math:`r_1 = v\Delta t`,
      :math:`r_2 = a(q, v, t)\Delta t^2/2`, the rest 0).

    A start-up evaluation (Verlet's first, Gear's start) reads the committed contact memory and
    its new memory is not kept, as in the numpy engine. ``inv`` (n_bodies, 3) holds 1/m,
    1/m, 1/I (0 for fixed bodies); ``grav`` the gravity acceleration and ``weight`` the weight m g
    of free bodies (n_bodies, 2); ``kin`` (n_bodies, 2) the masses and inertias of the free bodies
    (for the kinetic energy); ``x, z0`` (n_sites, 2) the site centres now and at the last build.
    ``lc, lp, smat, wmat, tab, roll`` are the law table of :func:`forces`.
    ``integ`` and ``prev`` (5,) are the ledger's integrals and last powers (trapezoidal rule),
    ``runaway = [start energy, energy added, factor]``; ``overlap_acc = [pending, peak]``;
    ``counters = [neighbour builds, force evaluations]``. The walls (sphere centres ``C0`` and flat
    segments ``fS + s fD`` in their own frames, motions ``M``) are placed at every evaluation time by
    :func:`place_walls` when ``moving``; ``t_build`` (1,) is the time of the last neighbour build.

    Returns ``(status, steps_done, t, start, J, H)`` (the candidate list of :func:`build_lists`); ``status`` is :data:`DONE`, or
    :data:`NON_FINITE`, :data:`OVERLAP` or :data:`RUNAWAY` (a candidate: Python checks the
    elastic energy too) at the step where a check failed, with that step complete.
    """
    q, v, a, R, RP = _enter(q3, v3, a3, R3)       # body-major working copies (see _enter)
    nb = q.shape[0]
    nk = R.shape[0]
    nd = 3 * nb
    delta = np.empty(nd if nk > 0 else 0)         # (Gear's error signal: nothing for the other methods)
    qf = q.reshape(nd)                            # (views of q, v, a by dof)
    vf = v.reshape(nd)
    af = a.reshape(nd)
    k = H.shape[0]
    F = np.zeros((nb, 3))
    width = N_RECORD if roll is not None else N_RECORD - 1      # the contact buffer: for the ledger
    cb, cbi, cbj = _ledger_buffers(np.empty((0, width)), np.empty(0, np.int64), np.empty(0, np.int64),
                                   J.shape[0] if ledger else 0)
    pw = np.zeros(5)
    half = 0.5 * dt
    c2 = 0.5 * dt * dt
    status = DONE
    done = 0
    ns = sb.shape[0]
    verlet = method == INTEG_VELOCITY_VERLET
    gear = method == INTEG_GEAR
    for kstep in range(n_steps):
        last = end_is_last and kstep == n_steps - 1
        watch = (step + 1) % check_every == 0 or last
        # ---- start-up evaluation at (q, v, t) (its memory is not kept)
        if (verlet and not a_valid) or (gear and not r_valid):
            if moving:
                place_walls(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK)
            site_positions(q, sb, off, rigid, x)
            scr = np.zeros((k, J.shape[0]))         # (its memory goes to a scratch buffer, then is dropped)
            nc, worst = forces(q, v, x, sb, rad, mass, start, J, H, scr, E, er, e_wall, fA, fE, f_wall, WK, lc, lp,
                               smat, wmat, tab, roll, ulaw, dt, F, ledger, cb, cbi, cbj)
            if watch:
                overlap_acc[0] = max(overlap_acc[0], worst)
            counters[1] += 1
            _accelerate(F, inv, grav, a, v, 0.0, False)
            a_valid = True
            if gear:
                _gear_start(R, qf, vf, af, dt, c2)
                r_valid = True
        # ---- to the evaluation point
        if verlet:
            kick_drift(af, vf, qf, half, dt)         # half kick, drift (on the flat views: vectorised)
            t += dt
        elif gear:
            for jj in range(nk):                    # predict: the Pascal triangle, summed in order of k
                for d in range(nd):
                    RP[jj, d] = binom[jj, jj] * R[jj, d]
                for kk in range(jj + 1, nk):
                    cjk = binom[jj, kk]
                    for d in range(nd):
                        RP[jj, d] += cjk * R[kk, d]
            for d in range(nd):
                qf[d] = RP[0, d]
                vf[d] = RP[1, d] / dt
            t += dt
        # ---- one evaluation at (q, v, t), after the walls and the list are brought up to date
        dmax2 = place_sites(q, sb, off, rigid, x, z0)       # (and the largest squared move since the last build)
        dwall = 0.0
        if moving:
            place_walls(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK)
            dwall = wall_displacement(M, reach, t_build[0], t)
        dsite = math.sqrt(dmax2)
        if not (2.0 * dsite <= skin and dsite + dwall <= skin):   # (or with a moving wall, skin in all)
            start, J, H = build_lists(x, rad, sb, fixed, any_fixed, skin, E, er, fA, fE, start, J, H)
            z0[:, :] = x
            t_build[0] = t
            counters[0] += 1
            cb, cbi, cbj = _ledger_buffers(cb, cbi, cbj, J.shape[0] if ledger else 0)
        # (the memory is updated in place, H in and H out: a row reads its own memory, then writes it,
        # and no other row reads it; one buffer instead of two halves the bytes the memory moves)
        nc, worst = forces(q, v, x, sb, rad, mass, start, J, H, H, E, er, e_wall, fA, fE, f_wall, WK, lc, lp,
                           smat, wmat, tab, roll, ulaw, dt, F, ledger, cb, cbi, cbj)
        counters[1] += 1
        _accelerate(F, inv, grav, a, v, half, verlet)          # (velocity Verlet: and the second half kick)
        # ---- from the evaluation to the end of the step
        if gear:
            for d in range(nd):                     # correct with the error signal a dt^2/2 - r_2^p
                delta[d] = af[d] * c2 - RP[2, d]
            for kk in range(nk):
                ck = gc[kk]
                for d in range(nd):
                    RP[kk, d] += ck * delta[d]
            for d in range(nd):
                qf[d] = RP[0, d]
                vf[d] = RP[1, d] / dt
            R, RP = RP, R
        elif method == INTEG_SYMPLECTIC_EULER:
            for d in range(nd):                     # kick, then drift with the new velocity
                vf[d] += af[d] * dt
                qf[d] += vf[d] * dt
            t += dt
        elif not verlet:                            # explicit Euler: both from the old values
            for d in range(nd):
                dq = vf[d] * dt
                vf[d] += af[d] * dt
                qf[d] += dq
            t += dt
        if ledger:
            powers(v, weight, cb, cbi, cbj, nc, WK, roll, pw)
            _book(pw, prev, integ, half)
        step += 1
        done += 1
        if watch:
            overlap_acc[0] = max(overlap_acc[0], worst)
        if step % check_every == 0 or last:
            status = _check(q, v, overlap_acc, max_overlap, ledger, kin, integ, runaway)
            if status != DONE:
                break
    _leave(q, v, a, R, q3, v3, a3, R3)
    return status, done, t, start, J, H


#: public name of :func:`_rows`, the serial contact loop over the sites ``i0 <= i < i1`` (the threaded
#: kernel's chunks and ``benchmarks/chunk_costs.py`` call it on a range of sites; its arguments are those of
#: :func:`forces` plus the range first and the destination tables last)
contact_rows = _rows
#: public name of :func:`_closest`, the closest point of the segment ``A + s E`` (``s`` in [0, 1]) to a point
closest_point = _closest

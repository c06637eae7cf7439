r"""The template of the compiled contact loop and drivers; :mod:`granular.engine.loop_builder` fills in the laws.

This module is the **template** from which the compiled engine builds the loop of a scene: the
contact loop (:func:`forces`, :func:`_rows`), the time-step driver (:func:`run_steps`) and their
multi-threaded twins (:func:`threaded_forces`, :func:`threaded_run_steps`). Everything in it is the
same for every law but one block, the *law dispatch* between the two ``LAWS`` marker lines:
:func:`granular.engine.loop_builder.contact_loop` copies this file, writes in that block the laws of a
scene, and imports the copy (Numba compiles and caches it; see that module). Here, as a module of its
own, the block holds no law at all (every contact gets zero force): it is a template, never run.

The contact loop :func:`_rows` is the order of one candidate row, each step a small function with one
concern, which LLVM inlines into it (one loop body again, the arithmetic and machine code of the
single function it was): the partner (:func:`_partner`: a site, a wall sphere or a flat wall's closest point),
its image across a periodic or Lees-Edwards edge (:func:`_image`), the touch test and contact point
(:func:`_touch`, :func:`_contact_point`), the branch vectors and relative velocity (:func:`_kinematics`),
the law and its memory, the rolling couple (:func:`_couple`), the force into the destination rows
(:func:`_destinations`, :func:`_add_force`) and the ledger's record (:func:`_record`). The drivers
:func:`run_steps` and :func:`threaded_run_steps` are the order of a step; they share the bookkeeping
(:func:`_walls_moved`, :func:`_stale`, :func:`_built`, :func:`_started`, :func:`_book_step`, :func:`_checked`) and the
serial driver's updates are named too (:func:`_gear_predict`, :func:`_gear_correct`,
:func:`_explicit_euler`, :func:`_wrap_drifted`, :func:`_start_up`).

The laws are a small table of *slots*, one per law of the scene (one, or one per law of a
:class:`~granular.MaterialTable`):

* ``lc`` (n_slots,) int64: each slot's *kind*, the index of its kernel among the scene's kernels
  (one kind per law class's ``kernel`` function and number of parameters);
* ``lp`` (n_slots, n_parameters) float64: each slot's parameters, the law's
  :meth:`~granular.contact_laws.ContactLaw.parameters` (padded with zeros to the widest law of the
  scene);
* ``roll`` (n_slots, 3) float64 or None: ``[rolling, mu_r, eta]`` of a
  :class:`~granular.RollingResistance` around a slot's law (None: no slot has one, and Numba compiles
  the loop without the couple).

The generated block defines ``_params(lp, s)``, slot ``s``'s parameters as a tuple of the widest
law's length (loaded once per contact, or once per call for a single law), and
``_law(kind, pt, overlap, vn, vt, m_i, m_j, wall, r_i, r_j, h0, h1, dt)``, which calls kind ``kind``'s
kernel with that law's own parameters ``pt[:n]`` and effective radius, and returns ``(f_n, f_n^diss,
f_t, h0_new, h1_new)`` (memory slots the law does not use are returned as 0). The kernels are the laws'
own ``kernel`` staticmethods (:class:`~granular.contact_laws.ScalarLaw` contract), compiled with
``numba.njit`` and bound to the names ``_k0, _k1, ...`` of the copy before its first compilation: Numba
resolves them at compile time and inlines them into the loop, so a user's law runs as fast as a
built-in one.

With one law (``tab`` is None) every contact uses slot 0. With a :class:`~granular.MaterialTable`,
``tab`` (n_materials, n_materials) int64 gives the slot of each pair of (dense) material indices,
``smat`` (n_sites,) the material index of each site and ``wmat`` (n_walls,) that of each wall; Numba
compiles the two cases separately (the ``tab is None`` branches are pruned), so the one-law loop
keeps its loop-invariant parameters.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from granular.engine.kernels import (DONE, INTEG_GEAR, INTEG_SYMPLECTIC_EULER, INTEG_VELOCITY_VERLET, N_RECORD, _FAST,
                                     _accelerate, _book, _check, _closest, _enter, _gear_start, _leave,
                                     _ledger_buffers, build_lists, jump_work, kick_drift, min_image, place_sites,
                                     place_walls, powers, sheared_image, site_positions, wall_displacement,
                                     wrap_bodies, wrap_sheared)

__all__ = ["forces", "run_steps", "threaded_forces", "threaded_run_steps", "contact_rows"]

#: the threaded kernels, :mod:`granular.engine.parallel`, which the threaded functions call: bound by
#: :func:`granular.engine.loop_builder.with_threads` before their first call (a run with ``threads=1``
#: never imports that module)
P = None


@njit(cache=True, inline="always", fastmath=_FAST)
def _rstar(ri, rphys):
    """The effective radius :math:`R^* = r_i r_j / (r_i + r_j)`, :math:`r_i` at a flat wall (``rphys`` infinite):
    computed only where a law or the rolling couple needs it (a division the linear laws skip: unused, it is
    compiled out)."""
    return ri if rphys == np.inf else ri * rphys / (ri + rphys)


# ---- LAWS: the law dispatch (granular.engine.loop_builder writes the scene's laws between these lines) ----
@njit(cache=True, inline="always")
def _params(lp, s):
    """Slot ``s``'s parameters as a tuple (the template: no parameters)."""
    return ()


@njit(cache=True, inline="always", fastmath=_FAST)
def _law(kind, pt, overlap, vn, vt, mi, mj, wall, ri, rphys, h0, h1, dt):
    """One contact's ``(f_n, f_n^diss, f_t, h0_new, h1_new)`` (the template: no law, no force)."""
    return 0.0, 0.0, 0.0, 0.0, 0.0
# ---- LAWS end ----


@njit(cache=True, inline="always")
def _slot(tab, smat, wmat, i, j, ns, wall, wall_id):
    """The law slot of the contact of site ``i`` with partner ``j`` (a site, or wall ``wall_id``): ``tab[m_i, m_j]``."""
    mj = wmat[wall_id] if wall else smat[j]
    return tab[smat[i], mj]


@njit(cache=True, fastmath=_FAST)
def forces(q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK, lc, lp, smat, wmat, tab,
           roll, dt, F, record, cb, cbi, cbj, box=None, shear=None):
    r"""All contact forces into ``F`` (n_bodies, 3), new memory into ``Hn``.

    ``Hn`` may be ``H`` itself, and the drivers pass it so (the memory updated in place): a row
    reads its memory ``H[:, row]`` before it writes ``Hn[:, row]``, and no other row reads it.

    Rows are visited site by site, each site's partners in the order of :func:`build_lists`
    (sites, wall spheres, flat walls), so the sums are in a fixed order whatever the candidate
    list holds: results do not depend on when it was rebuilt. A wall is a pseudo-body of infinite
    mass moving with the kinematics ``WK`` of :func:`place_walls`. The law of a contact is slot 0
    of ``lc, lp`` (each slot's law kind and parameters, see the module docstring) when ``tab`` is None, else slot ``tab[smat[i], m_j]`` (``m_j = smat[j]`` for a
    site, ``wmat[w]`` for wall ``w``; see the module docstring). A slot with rolling resistance
    adds the couple

    .. math:: \tau_i = -\operatorname{sign}(\omega_i-\omega_j)\,\min(\eta|\omega_i-\omega_j|,\ \mu_r R^*|f_n|),
              \qquad \tau_j = -\tau_i

    (:class:`~granular.RollingResistance`; :math:`\omega_j` a wall's spin, :math:`R^* = r_i` at a
    flat wall). ``roll`` is None when no slot has rolling resistance (then Numba prunes the couple
    from the loop, which stays exactly the one-law loop without it), else (n_slots, 3) float64:
    ``[rolling, mu_r, eta]`` of each slot (``rolling`` 1.0 or 0.0). With ``record`` (the energy ledger is on), each touching contact is recorded in
    the contact buffer ``cb`` (n, :data:`N_RECORD`): normal, both branch vectors, dashpot force,
    friction force, contact point, normal force and rolling torque; ``cbj`` is the partner body, or
    ``-1 - w`` for wall ``w``. Returns ``(n_contacts, largest overlap / smaller radius)``.

    One loop body serves every kind of partner (its point, radius and body differ); it is
    written with scalars only, so that no array changes hands inside the loop.

    ``box`` is the periodic box of :func:`granular.engine.kernels.box_array`, or None (no periodic
    axis: Numba compiles the loop without it, the loop it was before boundaries existed). With a box, a
    site pair's separation :math:`\mathbf r_j - \mathbf r_i` is its minimum image
    (:func:`granular.engine.kernels.min_image`) along the periodic axes, and the partner's branch vector
    :math:`\mathbf p - \mathbf X_j` is taken to body *j*'s centre shifted as site *j* was (its image next
    to site *i*), as the reference engine does; a wall's geometry is taken where the site is.

    ``shear`` is a Lees-Edwards box's :func:`granular.engine.kernels.shear_array` (``box`` then its box), or
    None (compiled out). With it a site pair's separation is its sheared minimum image at the offset
    ``shear[2]`` (:func:`granular.engine.kernels.sheared_image`, :math:`k_y` rows of images apart), body *j*'s
    image moves :math:`-k_y\dot\gamma L_y` faster along x (``shear[1]``: the relative velocity at the contact
    changes so, as in :meth:`LeesEdwards.image <granular.boundaries.LeesEdwards.image>`), and the record has
    one column more, :math:`k_y` (column :data:`N_RECORD`, for the ledger's boundary work).
    """
    F[:] = 0.0
    return _rows(0, sb.shape[0], q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK, lc, lp,
                 smat, wmat, tab, roll, dt, F, record, cb, cbi, cbj, None, None, None, box, shear)


# ---- the contact loop's pieces, one concern each. Plain njit functions, which LLVM inlines into _rows (measured:
# the compiled forces of 4000 disks are 3103 instructions, 3098 as one function, no call left); with
# inline="always" (Numba's IR inlining) the code was the same but the loop's cold compilation 10 % (serial) to
# 18 % (threaded) longer


@njit(cache=True, fastmath=_FAST)
def _slot_law(lc, lp, roll, s):
    """Slot ``s`` of the law table: ``(kind, parameters, rolling, mu_r, eta)`` (the last three 0.0 without ``roll``).

    ``kind = lc[s]`` picks the kernel in :func:`_law`, the parameters are the tuple :func:`_params` reads from row
    ``s`` of ``lp``, and ``roll[s] = [rolling, mu_r, eta]`` describes the slot's rolling couple."""
    r_on, r_mu, r_eta = 0.0, 0.0, 0.0
    if roll is not None:
        r_on, r_mu, r_eta = roll[s, 0], roll[s, 1], roll[s, 2]
    return lc[s], _params(lp, s), r_on, r_mu, r_eta


@njit(cache=True, fastmath=_FAST)
def _frame(box, shear):
    r"""The periodic frame, read once per call: ``(periodic_x, periodic_y, L_x, L_y, delta, v_jump)``.

    From :func:`granular.engine.kernels.box_array` (the flags and lengths; False, 0.0 without a box) and
    :func:`granular.engine.kernels.shear_array` (a Lees-Edwards box's offset :math:`\delta` and the images'
    velocity :math:`\dot\gamma L_y`; 0.0 without one)."""
    bpx, bpy, bLx, bLy = False, False, 0.0, 0.0
    if box is not None:
        bpx, bpy, bLx, bLy = box[4] != 0.0, box[5] != 0.0, box[2], box[3]
    sdelta, svj = 0.0, 0.0
    if shear is not None:
        sdelta, svj = shear[2], shear[1]
    return bpx, bpy, bLx, bLy, sdelta, svj


@njit(cache=True, fastmath=_FAST)
def _partner(j, ns, ne, xi, yi, x, rad, sb, E, er, e_wall, fA, fE, f_wall):
    r"""Row partner ``j`` of the site at ``(x_i, y_i)``: ``(p_x, p_y, r_j, r_phys, b_j, wall_id, nf_x, nf_y)``.

    A candidate index counts the sites first (``j < ns``: site *j* at ``x[j]``, radius ``rad[j]``, body
    ``b_j = sb[j]``), then the ``ne`` wall spheres (``E``, radii ``er``, of wall ``e_wall``), then the flat
    walls: segment *w* from ``fA[w]`` along ``fE[w]``, whose partner point is the segment's point closest to
    the site (:func:`granular.engine.kernels._closest`), of radius 0 and physical radius :math:`\infty` (a
    flat wall's :math:`R^* = r_i`). A wall's body is ``b_j = -1``. ``(nf_x, nf_y)`` is the normal to take if
    the site's centre lies on the partner's: :math:`(1, 0)`, or a flat wall's :math:`(e_y, -e_x)/|e|`.
    """
    nfx, nfy = 1.0, 0.0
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
    return pjx, pjy, rj, rphys, bj, wall_id, nfx, nfy


@njit(cache=True, fastmath=_FAST)
def _image(dx, dy, site, bpx, bpy, bLx, bLy, sdelta, box, shear):
    r"""The separation :math:`\mathbf r_j - \mathbf r_i` of a site pair taken to *j*'s image next to *i*: ``(dx, dy, s_x, s_y, k_y)``.

    In a periodic box (``box``) the minimum image along each periodic axis
    (:func:`granular.engine.kernels.min_image`, :math:`\Delta - L\,\mathrm{rint}(\Delta/L)`); in a Lees-Edwards
    box (``shear``) the sheared minimum image at the offset ``sdelta``, :math:`k_y` rows of images apart
    (:func:`granular.engine.kernels.sheared_image`). :math:`\mathbf s` is the shift from *j* to its image (body
    *j*'s centre moves with it). A wall (``site`` False) is taken where it is: no shift, :math:`k_y = 0`.
    """
    sx = 0.0
    sy = 0.0
    ky = 0.0
    if shear is not None:                     # (a site pair across a sliding edge: its sheared image)
        if site:
            mx, my, ky = sheared_image(dx, dy, bLx, bLy, sdelta)
            sx = mx - dx
            sy = my - dy
            dx = mx
            dy = my
    elif box is not None:                     # (a site pair across a periodic boundary: its nearest image)
        if site:
            mx = min_image(dx, bLx, bpx)
            my = min_image(dy, bLy, bpy)
            sx = mx - dx
            sy = my - dy
            dx = mx
            dy = my
    return dx, dy, sx, sy, ky


@njit(cache=True, fastmath=_FAST)
def _touch(dx, dy, rsum):
    """``(touching, d)``: whether the centres ``(dx, dy)`` apart are closer than ``rsum`` and their distance
    ``d`` (0.0 when they do not touch: the square root only for the rows that touch)."""
    d2 = dx * dx + dy * dy
    touching = d2 < rsum * rsum
    d = 0.0
    if touching:
        d = math.sqrt(d2)
        touching = d < rsum
    return touching, d


@njit(cache=True, fastmath=_FAST)
def _contact_point(dx, dy, d, rsum, nfx, nfy, xi, yi, ri):
    r"""The contact's geometry: ``(overlap, n_x, n_y, p_x, p_y)``.

    Overlap :math:`\xi = r_i + r_j - d`, normal :math:`\mathbf n = (\mathbf r_j - \mathbf r_i)/d` from *i* to
    *j* (the fallback ``(nf_x, nf_y)`` of :func:`_partner` at :math:`d = 0`) and contact point
    :math:`\mathbf p = \mathbf r_i + (r_i - \xi/2)\,\mathbf n`, the middle of the overlap."""
    overlap = rsum - d
    if d > 0.0:
        inv = 1.0 / d
        nx = dx * inv
        ny = dy * inv
    else:
        nx = nfx
        ny = nfy
    li = ri - 0.5 * overlap
    return overlap, nx, ny, xi + li * nx, yi + li * ny


@njit(cache=True, fastmath=_FAST)
def _kinematics(pcx, pcy, nx, ny, bi, bj, wall_id, sx, sy, ky, svj, q, v, mass, WK, box, shear):
    r"""Branch vectors and relative velocity at the contact point: ``(a_ix, a_iy, a_jx, a_jy, w_i, w_j, m_j, v_n, v_t)``.

    :math:`\mathbf a_i = \mathbf p - \mathbf X_i`, and the velocity of body *i*'s material there
    :math:`\mathbf V_i + \omega_i \hat z\times\mathbf a_i`; the partner's likewise: body *j* at its image
    (centre :math:`\mathbf X_j + \mathbf s` of :func:`_image`; in a Lees-Edwards box an image :math:`k_y`
    rows away moves :math:`-k_y\dot\gamma L_y` faster along x, ``svj`` :math:`= \dot\gamma L_y`), or a wall
    (``b_j < 0``), a pseudo-body of infinite mass ``m_j`` moving with the kinematics ``WK[wall_id] =
    [X, Y, omega, V_x, V_y]`` of :func:`granular.engine.kernels.place_walls`. With :math:`\mathbf w` the
    velocity of *i*'s material less *j*'s, :math:`v_n = \mathbf w\cdot\mathbf n` and
    :math:`v_t = \mathbf w\cdot\mathbf t`, :math:`\mathbf t = (-n_y, n_x)`."""
    aix = pcx - q[bi, 0]
    aiy = pcy - q[bi, 1]
    oi = v[bi, 2]
    wx = v[bi, 0] - oi * aiy
    wy = v[bi, 1] + oi * aix
    if bj < 0:                                # the wall's material velocity at the contact point
        ajx = pcx - WK[wall_id, 0]
        ajy = pcy - WK[wall_id, 1]
        om_j = WK[wall_id, 2]
        wx -= WK[wall_id, 3] - om_j * ajy
        wy -= WK[wall_id, 4] + om_j * ajx
        mj = np.inf
    else:
        ajx = pcx - q[bj, 0]
        ajy = pcy - q[bj, 1]
        if box is not None:                   # (body j's centre at its image next to site i, shifted as j)
            ajx = pcx - (q[bj, 0] + sx)
            ajy = pcy - (q[bj, 1] + sy)
        om_j = v[bj, 2]
        vjx = v[bj, 0]
        if shear is not None:                 # (j's image k_y rows away moves -k_y gamma Ly faster)
            vjx = vjx - ky * svj
        wx -= vjx - om_j * ajy
        wy -= v[bj, 1] + om_j * ajx
        mj = mass[bj]
    return aix, aiy, ajx, ajy, oi, om_j, mj, wx * nx + wy * ny, -wx * ny + wy * nx


@njit(cache=True, fastmath=_FAST)
def _couple(roll, r_on, r_mu, r_eta, oi, om_j, ri, rphys, fn):
    r"""The rolling couple on *i* (0.0 without rolling resistance):
    :math:`\tau_i = -\operatorname{sign}(\omega_i-\omega_j)\min(\eta|\omega_i-\omega_j|,\ \mu_r R^*|f_n|)`."""
    tau = 0.0
    if roll is not None:
        if r_on != 0.0:
            wr = oi - om_j
            tau = -np.sign(wr) * min(r_eta * abs(wr), r_mu * _rstar(ri, rphys) * abs(fn))
    return tau


@njit(cache=True, fastmath=_FAST)
def _destinations(bi, bj, sf, row, SF, DI, DJ):
    """The rows of ``F`` that take row ``row``'s two sides: the bodies ``(b_i, b_j)`` (the serial loop, ``SF``
    None), or the threaded loop's ``DI[row]`` / ``DJ[row]`` for the sides flagged in the site's byte ``sf``
    (bit 1: side *i*, bit 2: side *j*; see :func:`threaded_forces`)."""
    di = bi
    dj = bj
    if SF is not None:
        if (sf & 1) != 0:
            di = max(DI[row], 0)
        if (sf & 2) != 0:
            dj = max(DJ[row], 0)
    return di, dj


@njit(cache=True, fastmath=_FAST)
def _add_force(F, di, dj, fn, ft, nx, ny, aix, aiy, ajx, ajy, tau, wall):
    r"""Add the contact force :math:`\mathbf f = -f_n\mathbf n + f_t\mathbf t` and its torque
    :math:`\mathbf a_i\times\mathbf f + \tau` into row ``di`` of ``F`` (n, 3), their negatives (torque
    :math:`-(\mathbf a_j\times\mathbf f + \tau)`) into row ``dj`` unless the partner is a ``wall``."""
    fx = -fn * nx - ft * ny
    fy = -fn * ny + ft * nx
    F[di, 0] += fx
    F[di, 1] += fy
    F[di, 2] += (aix * fy - aiy * fx) + tau
    if not wall:
        F[dj, 0] -= fx
        F[dj, 1] -= fy
        F[dj, 2] -= (ajx * fy - ajy * fx) + tau


@njit(cache=True, fastmath=_FAST)
def _record(cb, cbi, cbj, c, bi, bj, wall_id, nx, ny, aix, aiy, ajx, ajy, fd, ft, pcx, pcy, fn, tau, ky, roll, shear):
    """Row ``c`` of the ledger's contact buffer: ``cbi[c] = b_i``, ``cbj[c] = b_j`` (``-1 - w`` for wall *w*) and
    ``cb[c]`` = normal, both branch vectors, dashpot force, friction force, contact point, normal force, then
    the rolling torque (with ``roll``) and :math:`k_y` (a sheared box, column :data:`N_RECORD`)."""
    cbi[c] = bi
    cbj[c] = -1 - wall_id if bj < 0 else bj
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
    if shear is not None:
        cb[c, N_RECORD] = ky


@njit(cache=True, fastmath=_FAST)
def _rows(i0, i1, q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK, lc, lp, smat, wmat,
          tab, roll, dt, F, record, cb, cbi, cbj, SF, DI, DJ, box=None, shear=None):
    r"""The contact loop of :func:`forces` over the sites ``i0 <= i < i1`` and their rows, in ascending order: adds into ``F``.

    The arguments from ``q`` to ``cbj`` are those of :func:`forces`. With ``DI`` None (the serial loop) a row's contributions go into its bodies' rows of
    ``F``, ``bi = sb[i]`` and ``bj = sb[j]``, and the ledger's buffer is filled contact by contact.
    The multi-threaded loop (:func:`threaded_forces`, one range of sites per thread)
    passes *destination* rows instead: the row's *i* side goes into ``F[DI[row]]`` and its *j* side
    into ``F[DJ[row]]``, which is the body's own row, or, for a body that another thread's rows also
    touch, a slot of that row alone below the bodies (the seam pass sums the slots afterwards); the
    ledger's buffer is then indexed by row (``cbi[row] = -1`` for a row that does not touch). The
    arithmetic is the same in both cases, only the index differs (a site's byte ``SF[i]`` says
    which sides of its rows have destinations). Numba compiles the two cases apart (``DI is None``
    is pruned). ``box`` and ``shear`` are :func:`forces`'s (None: compiled out). Returns ``(n_contacts, largest
    overlap / smaller radius)``.

    A row is: its partner (:func:`_partner`), the separation to the partner's image (:func:`_image`), the
    touch test (:func:`_touch`), the contact point (:func:`_contact_point`), the branch vectors and relative
    velocity (:func:`_kinematics`), the law (:func:`_law`, with a table on the pair's slot) and its memory,
    the rolling couple (:func:`_couple`), the force into the destination rows (:func:`_destinations`,
    :func:`_add_force`) and the ledger's record (:func:`_record`). The pieces are inlined by LLVM (the arithmetic
    and machine code of a single loop body); they pass scalars only, so that no array changes hands inside
    the loop.
    """
    ns = sb.shape[0]
    ne = E.shape[0]
    k = H.shape[0]
    kind, pt, r_on, r_mu, r_eta = _slot_law(lc, lp, roll, 0)     # (one law: loop-invariant; a table: per contact)
    bpx, bpy, bLx, bLy, sdelta, svj = _frame(box, shear)          # (the periodic box, loop-invariant: read once)
    nc = 0
    worst = 0.0
    lo = max(i0, 0)
    hi = max(i1, lo)
    sb_i, rad_i, x_i, start_i = sb[lo:hi], rad[lo:hi], x[lo:hi], start[lo:hi + 1]    # (the range's own sites,
    for s in range(hi - lo):                                                         # from 0: see below)
        # (indices that cannot be negative, and say so with max(., 0): Numba then drops its negative-index
        # wraparound from every array access that uses them; all the tables hold non-negative indices. The
        # range's sites are read through views that start at its first site, so that the loop over them
        # starts at a literal 0, as it does over all the sites in the serial kernel: with a start only
        # known at run time LLVM compiled the loop about 20 % slower, measured on the 16 000-disk pour)
        i = lo + s
        bi = max(sb_i[s], 0)
        ri = rad_i[s]
        xi = x_i[s, 0]
        yi = x_i[s, 1]
        sf = 0
        if SF is not None:
            sf = SF[i]
        for row in range(max(start_i[s], 0), start_i[s + 1]):
            j = max(J[row], 0)
            pjx, pjy, rj, rphys, bj, wall_id, nfx, nfy = _partner(j, ns, ne, xi, yi, x, rad, sb, E, er, e_wall, fA,
                                                                  fE, f_wall)
            dx, dy, sx, sy, ky = _image(pjx - xi, pjy - yi, j < ns, bpx, bpy, bLx, bLy, sdelta, box, shear)
            rsum = ri + rj
            touching, d = _touch(dx, dy, rsum)
            if not touching:                          # no memory for a row that does not touch
                for r in range(k):
                    Hn[r, row] = 0.0
                if SF is not None and record:         # (the threaded loop's row-indexed buffer)
                    cbi[row] = -1
                continue
            overlap, nx, ny, pcx, pcy = _contact_point(dx, dy, d, rsum, nfx, nfy, xi, yi, ri)
            aix, aiy, ajx, ajy, oi, om_j, mj, vn, vt = _kinematics(pcx, pcy, nx, ny, bi, bj, wall_id, sx, sy, ky, svj,
                                                                   q, v, mass, WK, box, shear)
            wall = bj < 0
            if tab is not None:                       # (a table: this pair's slot)
                kind, pt, r_on, r_mu, r_eta = _slot_law(lc, lp, roll, _slot(tab, smat, wmat, i, j, ns, wall, wall_id))
            h0 = H[0, row] if k > 0 else 0.0          # the law, and its memory
            h1 = H[1, row] if k > 1 else 0.0
            fn, fd, ft, m0, m1 = _law(kind, pt, overlap, vn, vt, mass[bi], mj, wall, ri, rphys, h0, h1, dt)
            if k > 0:
                Hn[0, row] = m0
            if k > 1:
                Hn[1, row] = m1
            tau = _couple(roll, r_on, r_mu, r_eta, oi, om_j, ri, rphys, fn)
            di, dj = _destinations(bi, bj, sf, row, SF, DI, DJ)
            _add_force(F, di, dj, fn, ft, nx, ny, aix, aiy, ajx, ajy, tau, wall)
            if record:
                _record(cb, cbi, cbj, nc if SF is None else row, bi, bj, wall_id, nx, ny, aix, aiy, ajx, ajy, fd, ft,
                        pcx, pcy, fn, tau, ky, roll, shear)
            nc += 1
            rmin = min(ri, rphys)
            if overlap > worst * rmin:                # (the division only for a new largest relative overlap)
                worst = max(worst, overlap / rmin)
    return nc, worst


# ---- the drivers' pieces: the serial updates and the bookkeeping both drivers share (no fastmath, as the drivers;
# inlined by Numba, so each driver compiles to the code of the single function it was)


@njit(cache=True, inline="always")
def _record_width(roll, shear):
    """Columns of the ledger's contact buffer: :data:`N_RECORD`, less the rolling torque's without ``roll``, plus
    the sheared box's :math:`k_y` with ``shear``."""
    width = N_RECORD if roll is not None else N_RECORD - 1
    if shear is not None:
        width = N_RECORD + 1
    return width


@njit(cache=True, inline="always")
def _gear_predict(R, RP, binom, qf, vf, dt):
    r"""Gear's predictor :math:`r^p_j = \sum_{k\ge j} C(k, j)\,r_k` (the Pascal triangle ``binom``, summed in
    order of *k*) into ``RP``, then the evaluation point :math:`q = r^p_0`, :math:`v = r^p_1/\Delta t` (by dof)."""
    nk = R.shape[0]
    nd = qf.shape[0]
    for jj in range(nk):
        for d in range(nd):
            RP[jj, d] = binom[jj, jj] * R[jj, d]
        for kk in range(jj + 1, nk):
            cjk = binom[jj, kk]
            for d in range(nd):
                RP[jj, d] += cjk * R[kk, d]
    for d in range(nd):
        qf[d] = RP[0, d]
        vf[d] = RP[1, d] / dt


@njit(cache=True, inline="always")
def _gear_correct(RP, gc, af, c2, qf, vf, dt, delta):
    r"""Gear's corrector :math:`r_k = r^p_k + c_k\,(a\,\Delta t^2/2 - r^p_2)` (``c2`` :math:`= \Delta t^2/2`; the error
    signal into ``delta``), then :math:`q = r_0`, :math:`v = r_1/\Delta t` (by dof)."""
    nd = qf.shape[0]
    for d in range(nd):
        delta[d] = af[d] * c2 - RP[2, d]
    for kk in range(RP.shape[0]):
        ck = gc[kk]
        for d in range(nd):
            RP[kk, d] += ck * delta[d]
    for d in range(nd):
        qf[d] = RP[0, d]
        vf[d] = RP[1, d] / dt


@njit(cache=True, inline="always")
def _explicit_euler(qf, vf, af, dt):
    r"""Explicit Euler by dof: :math:`q \mathrel{+}= v_{old}\,\Delta t`, :math:`v \mathrel{+}= a\,\Delta t`."""
    for d in range(qf.shape[0]):
        dq = vf[d] * dt
        vf[d] += af[d] * dt
        qf[d] += dq


@njit(cache=True, inline="always")
def _wrap(q, v, box, shear, t, jumps):
    """The wrap rule before an evaluation: the body centres into the box (:func:`granular.engine.kernels.wrap_bodies`),
    or a sheared box's :func:`granular.engine.kernels.wrap_sheared` at ``t`` (positions, x velocities, the offset);
    returns the number of sliding-edge crossings (0 without ``shear``; nothing at all without a box)."""
    crossed = 0
    if shear is not None:
        crossed = wrap_sheared(q, v, box, shear, t, jumps)
    elif box is not None:
        wrap_bodies(q, box)
    return crossed


@njit(cache=True, inline="always")
def _wrap_drifted(q, v, box, shear, t, jumps, gear, RP, qf, vf, dt, t_build):
    r"""The wrap rule after the drift (:func:`_wrap`), Gear's prediction following it: ``(crossings, slide)``.

    Gear's predicted :math:`r^p_0` takes the wrapped centres (the corrector corrects them), and in a sheared box
    :math:`r^p_1 \mathrel{+}= (v - r^p_1/\Delta t)\,\Delta t` takes the velocity jumps (the numpy Gear's update).
    ``slide`` :math:`= 3|\dot\gamma L_y|(t - t_{build})`, how far the sheared images slid since the build (the
    skin check's share; 0.0 without ``shear``)."""
    crossed = _wrap(q, v, box, shear, t, jumps)
    slide = 0.0
    if shear is not None:
        if gear:
            for d in range(qf.shape[0]):
                RP[0, d] = qf[d]
                RP[1, d] += (vf[d] - RP[1, d] / dt) * dt
        slide = 3.0 * abs(shear[1]) * (t - t_build[0])
    elif box is not None:
        if gear:
            for d in range(qf.shape[0]):
                RP[0, d] = qf[d]
    return crossed, slide


@njit(cache=True, inline="always")
def _walls_moved(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK, reach, t_build):
    """Moving walls placed at ``t`` (:func:`granular.engine.kernels.place_walls`); returns how far a wall point can
    have moved since the last build at ``t_build[0]`` (:func:`granular.engine.kernels.wall_displacement`)."""
    place_walls(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK)
    return wall_displacement(M, reach, t_build[0], t)


@njit(cache=True, inline="always")
def _stale(dsite, slide, dwall, skin):
    r"""Whether the candidate list must be rebuilt: it holds every pair that can touch while
    :math:`2 d_{site} + \text{slide} \le \text{skin}` and :math:`d_{site} + d_{wall} \le \text{skin}`, with
    :math:`d_{site}` the largest move of a site since the build, :math:`d_{wall}` the walls' (:func:`_walls_moved`)
    and ``slide`` the sheared images' (:func:`_wrap_drifted`). A NaN move rebuilds."""
    return not (2.0 * dsite + slide <= skin and dsite + dwall <= skin)


@njit(cache=True, inline="always")
def _built(x, z0, t, t_build, counters, cb, cbi, cbj, rows):
    """After a neighbour build at ``t``: the sites' reference centres ``z0``, the build's time and count, and the
    ledger's buffer with room for ``rows`` contacts (returned)."""
    z0[:, :] = x
    t_build[0] = t
    counters[0] += 1
    return _ledger_buffers(cb, cbi, cbj, rows)


@njit(cache=True, inline="always")
def _started(gear, R, qf, vf, af, dt, c2, watch, worst, overlap_acc, counters):
    """After a start-up evaluation: its count and overlap (on a watched step), and Gear's start from it
    (:func:`granular.engine.kernels._gear_start`)."""
    if watch:
        overlap_acc[0] = max(overlap_acc[0], worst)
    counters[1] += 1
    if gear:
        _gear_start(R, qf, vf, af, dt, c2)


@njit(cache=True, inline="always")
def _book_step(v, weight, cb, cbi, cbj, n, WK, roll, pw, prev, integ, half, shear):
    """The ledger's step: the powers of the step's last evaluation, its ``n`` recorded contacts
    (:func:`granular.engine.kernels.powers`), booked by the trapezoidal rule (:func:`granular.engine.kernels._book`)."""
    powers(v, weight, cb, cbi, cbj, n, WK, roll, pw, shear)
    _book(pw, prev, integ, half)


@njit(cache=True, inline="always")
def _checked(worst, q, v, overlap_acc, max_overlap, ledger, kin, integ, runaway):
    """The end of a watched step (a check step, or the last): its overlap folded into the pending peak, then the
    divergence check :func:`granular.engine.kernels._check` (its status: :data:`DONE` or the failure)."""
    overlap_acc[0] = max(overlap_acc[0], worst)
    return _check(q, v, overlap_acc, max_overlap, ledger, kin, integ, runaway)


@njit(cache=True, inline="always")
def _book_jumps(v, kin, jumps, vj, ledger, integ):
    r"""A sheared box's step with wraps: the kinetic energy the x-velocity jumps gave (:func:`granular.engine.kernels.jump_work`,
    ``vj`` :math:`= \dot\gamma L_y`) booked as the boundary's work after the step's trapezoid (with ``ledger``); clears
    ``jumps``."""
    w_jump = jump_work(v, kin, jumps, vj) if ledger else 0.0
    jumps[:] = 0.0
    if ledger:
        integ[1] += w_jump


@njit(cache=True)
def _start_up(t, q, v, a, F, x, sb, off, rigid, rad, mass, inv, grav, start, J, H, moving, M, C0, e_wall, E, er, fS,
              fD, f_wall, fA, fE, WK, lc, lp, smat, wmat, tab, roll, dt, ledger, cb, cbi, cbj, box, shear, jumps):
    """The serial start-up evaluation at ``(q, v, t)`` (velocity Verlet's first, Gear's start): walls, wrap, sites,
    :func:`forces` and the accelerations ``a``; its new memory goes to a scratch buffer and is dropped, as in the
    numpy engine. Returns ``(crossings of the wrap, largest relative overlap)``."""
    if moving:
        place_walls(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK)
    crossed = _wrap(q, v, box, shear, t, jumps)
    site_positions(q, sb, off, rigid, x)
    nc, worst = forces(q, v, x, sb, rad, mass, start, J, H, np.zeros((H.shape[0], J.shape[0])), E, er, e_wall, fA,
                       fE, f_wall, WK, lc, lp, smat, wmat, tab, roll, dt, F, ledger, cb, cbi, cbj, box, shear)
    _accelerate(F, inv, grav, a, v, 0.0, False)
    return crossed, worst


@njit(cache=True)
def run_steps(n_steps, dt, t, step, check_every, end_is_last, method, q3, v3, a3, a_valid, R3, r_valid, binom, gc,
              inv, grav, weight, kin,
              sb, off, rigid, rad, fixed, any_fixed, skin, x, z0, mass,
              start, J, H,
              C0, e_wall, E, er, fS, fD, f_wall, fA, fE, M, reach, moving, WK, t_build,
              lc, lp, smat, wmat, tab, roll, ledger, integ, prev, runaway, max_overlap, overlap_acc, counters,
              box=None, shear=None):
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

    ``box`` is the periodic box of :func:`granular.engine.kernels.box_array` (None: none, and Numba
    compiles the driver without it). With a box, the body centres are wrapped into it before every
    evaluation (:func:`granular.engine.kernels.wrap_bodies`; the wrap rule of
    :mod:`granular.engine.base`): for velocity Verlet and Gear right after the drift (Gear's predicted
    :math:`r_0` with them, which the corrector then corrects), for the Euler methods, whose evaluation
    opens the step, the drift of the step before; a start-up evaluation wraps too. The sites are then
    placed from the wrapped centres, the skin check takes minimum-image displacements, and the list and
    the contact loop minimum images. So the state after a step is a function of the step count alone,
    whatever the chunks of the run.

    ``shear`` is a Lees-Edwards box's :func:`granular.engine.kernels.shear_array` (None: none, compiled out).
    With it the wrap is :func:`granular.engine.kernels.wrap_sheared` at the evaluation's time (which also
    writes the offset the evaluation reads; x velocities jump by :math:`-k\dot\gamma L_y` at the y edge,
    Gear's predicted :math:`r_1` taking the jump as the numpy engine's Gear does: :math:`r_1 \mathrel{+}=
    (v - r_1/\Delta t)\,\Delta t`), the skin check takes sheared-image displacements plus the images'
    slide :math:`3|\dot\gamma L_y|(t - t_{build})`, the list and the loop sheared images, and the ledger
    books the sliding images' work under the walls' (the contacts' share in
    :func:`granular.engine.kernels.powers`, the jumps' in :func:`granular.engine.kernels.jump_work`, after
    the step's trapezoid, as the numpy engine books them).

    Returns ``(status, steps_done, t, start, J, H)`` (the candidate list of :func:`build_lists`); ``status`` is :data:`DONE`, or
    :data:`NON_FINITE`, :data:`OVERLAP` or :data:`RUNAWAY` (a candidate: Python checks the
    elastic energy too) at the step where a check failed, with that step complete.
    """
    q, v, a, R, RP = _enter(q3, v3, a3, R3)       # body-major working copies (see _enter)
    nb = q.shape[0]
    nd = 3 * nb
    delta = np.empty(nd if R.shape[0] > 0 else 0)   # (Gear's error signal: nothing for the other methods)
    qf, vf, af = q.reshape(nd), v.reshape(nd), a.reshape(nd)     # (views of q, v, a by dof)
    F = np.zeros((nb, 3))
    cb, cbi, cbj = _ledger_buffers(np.empty((0, _record_width(roll, shear))), np.empty(0, np.int64),
                                   np.empty(0, np.int64), J.shape[0] if ledger else 0)   # (the ledger's contacts)
    jumps = np.zeros(nb if shear is not None else 0)            # (a sheared box: the rows each body crossed)
    crossed = 0
    slide = 0.0                                   # (a sheared box: how far the images slid since the build)
    pw = np.zeros(5)
    half, c2 = 0.5 * dt, 0.5 * dt * dt
    status, done = DONE, 0
    verlet, gear = method == INTEG_VELOCITY_VERLET, method == INTEG_GEAR
    for kstep in range(n_steps):
        last = end_is_last and kstep == n_steps - 1
        watch = (step + 1) % check_every == 0 or last
        if (verlet and not a_valid) or (gear and not r_valid):   # ---- start-up evaluation at (q, v, t)
            n_cross, worst = _start_up(t, q, v, a, F, x, sb, off, rigid, rad, mass, inv, grav, start, J, H, moving, M,
                                       C0, e_wall, E, er, fS, fD, f_wall, fA, fE, WK, lc, lp, smat, wmat, tab, roll,
                                       dt, ledger, cb, cbi, cbj, box, shear, jumps)
            crossed += n_cross
            _started(gear, R, qf, vf, af, dt, c2, watch, worst, overlap_acc, counters)
            a_valid, r_valid = True, r_valid or gear
        # ---- to the evaluation point, the bodies wrapped (Verlet, Gear: right after the drift; Euler: the last one's)
        if verlet:
            kick_drift(af, vf, qf, half, dt)         # half kick, drift (on the flat views: vectorised)
            t += dt
        elif gear:
            _gear_predict(R, RP, binom, qf, vf, dt)
            t += dt
        if box is not None:
            n_cross, slide = _wrap_drifted(q, v, box, shear, t, jumps, gear, RP, qf, vf, dt, t_build)
            crossed += n_cross
        # ---- one evaluation at (q, v, t), after the walls and the list are brought up to date
        dsite = math.sqrt(place_sites(q, sb, off, rigid, x, z0, box, shear))   # (the largest move since the build)
        dwall = _walls_moved(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK, reach, t_build) if moving else 0.0
        if _stale(dsite, slide, dwall, skin):
            start, J, H = build_lists(x, rad, sb, fixed, any_fixed, skin, E, er, fA, fE, start, J, H, box, shear)
            cb, cbi, cbj = _built(x, z0, t, t_build, counters, cb, cbi, cbj, J.shape[0] if ledger else 0)
        # (the memory is updated in place, H in and H out: a row reads its own memory, then writes it,
        # and no other row reads it; one buffer instead of two halves the bytes the memory moves)
        nc, worst = forces(q, v, x, sb, rad, mass, start, J, H, H, E, er, e_wall, fA, fE, f_wall, WK, lc, lp,
                           smat, wmat, tab, roll, dt, F, ledger, cb, cbi, cbj, box, shear)
        counters[1] += 1
        _accelerate(F, inv, grav, a, v, half, verlet)          # (velocity Verlet: and the second half kick)
        # ---- from the evaluation to the end of the step
        if gear:
            _gear_correct(RP, gc, af, c2, qf, vf, dt, delta)
            R, RP = RP, R
        elif method == INTEG_SYMPLECTIC_EULER:
            kick_drift(af, vf, qf, dt, dt)          # kick, then drift with the new velocity
            t += dt
        elif not verlet:
            _explicit_euler(qf, vf, af, dt)
            t += dt
        if ledger:
            _book_step(v, weight, cb, cbi, cbj, nc, WK, roll, pw, prev, integ, half, shear)
        if shear is not None and crossed:            # (the x-velocity jumps of this step's wraps: the boundary's work)
            _book_jumps(v, kin, jumps, shear[1], ledger, integ)
            crossed = 0
        step += 1
        done += 1
        if watch:                                    # (a check step, or the last)
            status = _checked(worst, q, v, overlap_acc, max_overlap, ledger, kin, integ, runaway)
            if status != DONE:
                break
    _leave(q, v, a, R, q3, v3, a3, R3)
    return status, done, t, start, J, H


@njit(cache=True, parallel=True, fastmath=_FAST)
def threaded_forces(q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK, lc, lp, smat, wmat, tab,
           roll, dt, record, cb, cbi, cbj, tables, scratch, box=None):
    r"""All contact forces into the force buffer ``scratch[0]``, new memory into ``Hn``: chunks of rows on the threads, then the seam.

    The arguments up to ``cbj`` are those of :func:`forces` but ``F`` (with
    the ledger's buffer ``cb`` indexed by row, see the module docstring); ``tables`` those of
    :func:`granular.engine.parallel.seam_tables`, ``scratch`` those of :func:`granular.engine.parallel.force_scratch`, whose buffer ``FX`` takes the
    forces: ``FX[:n_bodies]`` is the serial kernels' ``F`` (n_bodies, 3).

    ``prange`` over the chunks: each chunk zeroes the non-seam bodies it owns (one run of ``FX`` when
    the sites are grouped by body, ``band[c, 2:4]``) and its slots, then runs the serial loop's body
    over its rows in ascending order, each row side adding into its destination row (``DI``,
    ``DJ``): a non-seam body's own row, or a seam body's slot. Outside the chunk's band of seam
    sites (``band[c, 0:2]``) every destination is the body's own row, and the chunk runs the very
    specialisation of :func:`_rows` that the serial kernel runs (no
    destinations, ``None``). It is given the run-time ``record`` flag, not a literal ``False``: a
    literal makes Numba compile another specialisation, which LLVM contracted differently (other
    bits, caught by ``tests/test_threads.py``). With the ledger on (``record``) the chunk runs
    every row with destinations, since the ledger's buffer is indexed by row. Then each
    seam body sums its slots in ascending row order from 0.0. Every body thus gets the serial loop's
    additions in the serial order (a *j* side's slot holds ``0.0 - f``, and ``s + (0.0 - f)``
    equals ``s - f`` in IEEE arithmetic; a row that does not touch leaves its slot at 0.0, and
    adding 0.0 changes no sum that starts at 0.0): the same bits. Returns ``(n_contacts, largest
    overlap / smaller radius)``.
    """
    cut, bcut, SF, DI, DJ, zbase, ostart, OB, sstart, SB, SL, band = tables
    FX, cnt, wst = scratch
    nch = cut.shape[0] - 1
    FXf = FX.reshape(3 * FX.shape[0])
    for c in prange(nch):
        FXf[3 * band[c, 2]:3 * band[c, 3]] = 0.0     # the bodies this chunk owns (sites grouped by body), or
        for e in range(ostart[c], ostart[c + 1]):     # the non-seam bodies it owns; its slots; then its rows
            b = OB[e]
            FX[b, 0] = 0.0
            FX[b, 1] = 0.0
            FX[b, 2] = 0.0
        for d in range(zbase[c], zbase[c + 1]):
            FX[d, 0] = 0.0
            FX[d, 1] = 0.0
            FX[d, 2] = 0.0
        if record:                                    # (the ledger's buffer by row: every row with destinations)
            cnt[c], wst[c] = _rows(cut[c], cut[c + 1], q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA,
                                   fE, f_wall, WK, lc, lp, smat, wmat, tab, roll, dt, FX, record, cb, cbi, cbj,
                                   SF, DI, DJ, box)
        else:                                         # the serial loop before and after the band, destinations in it
            lo = band[c, 0]
            hi = band[c, 1]
            n0, w0 = _rows(cut[c], lo, q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK,
                           lc, lp, smat, wmat, tab, roll, dt, FX, record, cb, cbi, cbj, None, None, None, box)
            n1, w1 = _rows(lo, hi, q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall, WK,
                           lc, lp, smat, wmat, tab, roll, dt, FX, record, cb, cbi, cbj, SF, DI, DJ, box)
            n2, w2 = _rows(hi, cut[c + 1], q, v, x, sb, rad, mass, start, J, H, Hn, E, er, e_wall, fA, fE, f_wall,
                           WK, lc, lp, smat, wmat, tab, roll, dt, FX, record, cb, cbi, cbj, None, None, None, box)
            cnt[c] = n0 + n1 + n2
            wst[c] = max(w0, max(w1, w2))
    for s in range(SB.shape[0]):                      # the seam: each seam body's slots, in ascending row order
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        for e in range(sstart[s], sstart[s + 1]):
            d = SL[e]
            f0 += FX[d, 0]
            f1 += FX[d, 1]
            f2 += FX[d, 2]
        b = SB[s]
        FX[b, 0] = f0
        FX[b, 1] = f1
        FX[b, 2] = f2
    nc = 0
    worst = 0.0
    for c in range(nch):
        nc += cnt[c]
        worst = max(worst, wst[c])
    return nc, worst


@njit(cache=True)
def _threaded_start_up(t, q, v, a, F, x, z0, sb, off, rigid, rad, mass, inv, grav, start, J, H, moving, M, C0,
                       e_wall, E, er, fS, fD, f_wall, fA, fE, WK, lc, lp, smat, wmat, tab, roll, dt, ledger, cb, cbi,
                       cbj, tables, scratch, box):
    """:func:`_start_up` on the threads (:func:`threaded_forces`, the parallel kernels ``P``): returns the largest
    relative overlap."""
    if moving:
        place_walls(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK)
    if box is not None:
        P.wrap_all(q, box, tables[1])
    P.place_all_sites(q, sb, off, rigid, x, z0, tables[0], box)
    nc, worst = threaded_forces(q, v, x, sb, rad, mass, start, J, H, np.zeros((H.shape[0], J.shape[0])), E, er, e_wall,
                                fA, fE, f_wall, WK, lc, lp, smat, wmat, tab, roll, dt, ledger, cb, cbi, cbj, tables,
                                scratch, box)
    P.accelerate_all(F, inv, grav, a, v, 0.0, False, tables[1])
    return worst


@njit(cache=True, inline="always")
def _threaded_drift(pending, verlet, gear, q, v, a, R, RP, qf, vf, af, F, inv, grav, binom, half, dt, bstart, sb, off,
                    rigid, x, z0, tables, box):
    """The threaded driver's way to the evaluation point: Verlet's drift or Gear's prediction, the wrap and the sites
    (:func:`granular.engine.parallel.close_and_open` when the last step's second half kick is ``pending``: one
    parallel region for both). Returns ``(largest move of a site since the build, whether t advances)``."""
    if pending:
        return math.sqrt(P.close_and_open(F, inv, grav, a, v, q, af, vf, qf, half, dt, bstart, sb, off, rigid, x, z0,
                                          tables[1], box)), True
    if verlet:
        P.kick_drift_all(qf, vf, af, half, dt, tables[1])
    elif gear:
        P.gear_predict(R, RP, binom, qf, vf, dt)
    if box is not None:                          # (the wrap rule, as in run_steps)
        P.wrap_all(q, box, tables[1])
        if gear:
            RP[0, :] = qf
    return math.sqrt(P.place_all_sites(q, sb, off, rigid, x, z0, tables[0], box)), verlet or gear


# One driver for both kernels sets, parameterised by the functions it calls (a factory closing over them, or
# the functions passed as arguments), would be the way to share the step loop with
# :func:`run_steps`; but Numba 0.68 cannot cache either (the cache key holds the
# closed-over or passed dispatchers' identities: measured, a new compilation in every process), and the
# driver takes ~10 s to compile. So the two drivers keep their own step loop (about 65 lines each: the
# order of the steps, calling different kernels) and share the rest as helpers: of this module (inlined by
# Numba; a helper is called only where its work is done, e.g. `if ledger:`, since an inlined helper's array
# arguments cost reference counts even when its body is pruned: measured, 1.5 % on the paper's box), the
# ledger's record width, the moving walls and the skin decision (_walls_moved, _stale), the bookkeeping of a
# build (_built) and of a start-up evaluation (_started), the ledger's step (_book_step) and a watched step's
# end with the divergence check (_checked); of :mod:`granular.engine.kernels`, the body-major copies in and out,
# Gear's start and the ledger's buffer. The threaded driver's own pieces (_threaded_start_up, _threaded_drift)
# are the serial ones' (_start_up, the drift and _wrap_drifted) on the threads.
@njit(cache=True)
def threaded_run_steps(n_steps, dt, t, step, check_every, end_is_last, method, q3, v3, a3, a_valid, R3, r_valid, binom, gc,
              inv, grav, weight, kin,
              sb, off, rigid, rad, fixed, any_fixed, skin, x, z0, mass,
              start, J, H,
              C0, e_wall, E, er, fS, fD, f_wall, fA, fE, M, reach, moving, WK, t_build,
              lc, lp, smat, wmat, tab, roll, ledger, integ, prev, runaway, max_overlap, overlap_acc, counters,
              threads, tables, box=None):
    r"""The multi-threaded :func:`run_steps`: the same arguments, steps and results, bit for bit.

    The driver loop is the serial one; the contact loop is :func:`threaded_forces` (one chunk of rows per
    thread, then the seam; the chunks and the seam tables of :func:`seam_tables` are rebuilt with
    the neighbour list), the site positions, the accelerations, the integrators' updates and the skin
    check run on Numba's threads (as many as ``numba.get_num_threads()`` says: the caller sets it).
    The neighbour list is searched in parallel (:func:`build_lists`); the energy ledger's sums stay
    serial. Two arguments more than the serial driver: ``threads``, the number of chunks of the contact
    loop (the caller's thread count; the results do not depend on it), passed rather than read with
    ``numba.get_num_threads()`` here, since a jitted call to that reads the threading layer through a
    run-time address, which Numba cannot cache; and ``tables``, the :func:`seam_tables` of ``start,
    J`` for ``threads`` chunks (the caller keeps them from call to call while the list stays: one
    serial pass over the rows less per call, 1.4 ms at 64 000 disks). Returns ``(status, steps_done,
    t, start, J, H, tables)``, the tables those of the list returned. ``box`` is :func:`run_steps`'s: the
    bodies are wrapped at the same points of the step, block by block on the threads (element-wise, the
    same bits).
    """
    q, v, a, R, RP = _enter(q3, v3, a3, R3)
    nb = q.shape[0]
    nd = 3 * nb
    qf, vf, af = q.reshape(nd), v.reshape(nd), a.reshape(nd)     # (views of q, v, a by dof)
    ns = sb.shape[0]
    cb, cbi, cbj = _ledger_buffers(np.empty((0, _record_width(roll, None))), np.empty(0, np.int64),
                                   np.empty(0, np.int64), J.shape[0] if ledger else 0)   # (by row: for the ledger)
    nch = max(int(threads), 1)                    # one chunk of rows per thread
    if tables[0].shape[0] != nch + 1 or tables[0][nch] != ns:       # (not this list's: made afresh)
        tables = P.seam_tables(start, J, sb, nb, nch, x, rad, E, er, fA, fE, box)
    scratch = P.force_scratch(tables)
    F = scratch[0][:nb]                           # (the bodies' rows of the force buffer)
    pw = np.zeros(5)
    half, c2 = 0.5 * dt, 0.5 * dt * dt
    status, done = DONE, 0
    verlet, gear = method == INTEG_VELOCITY_VERLET, method == INTEG_GEAR
    bstart, grouped = P.body_sites(sb, nb)
    pending = False                               # accelerations not yet taken (see close_and_open)
    for kstep in range(n_steps):
        last = end_is_last and kstep == n_steps - 1
        watch = (step + 1) % check_every == 0 or last
        if (verlet and not a_valid) or (gear and not r_valid):          # the start-up evaluation
            worst = _threaded_start_up(t, q, v, a, F, x, z0, sb, off, rigid, rad, mass, inv, grav, start, J, H, moving, M,
                                       C0, e_wall, E, er, fS, fD, f_wall, fA, fE, WK, lc, lp, smat, wmat, tab, roll,
                                       dt, ledger, cb, cbi, cbj, tables, scratch, box)
            _started(gear, R, qf, vf, af, dt, c2, watch, worst, overlap_acc, counters)
            a_valid, r_valid = True, r_valid or gear
        dsite, advance = _threaded_drift(pending, verlet, gear, q, v, a, R, RP, qf, vf, af, F, inv, grav, binom, half,
                                         dt, bstart, sb, off, rigid, x, z0, tables, box)   # (to the evaluation point)
        pending = False
        if advance:
            t += dt
        dwall = _walls_moved(t, M, C0, e_wall, E, fS, fD, f_wall, fA, fE, WK, reach, t_build) if moving else 0.0
        if _stale(dsite, 0.0, dwall, skin):
            start, J, H = P.build_lists(x, rad, sb, fixed, any_fixed, skin, E, er, fA, fE, start, J, H, box, nch)
            cb, cbi, cbj = _built(x, z0, t, t_build, counters, cb, cbi, cbj, J.shape[0] if ledger else 0)
            tables = P.seam_tables(start, J, sb, nb, nch, x, rad, E, er, fA, fE, box)
            scratch = P.force_scratch(tables)
            F = scratch[0][:nb]
        nc, worst = threaded_forces(q, v, x, sb, rad, mass, start, J, H, H, E, er, e_wall, fA, fE, f_wall, WK, lc, lp,
                                    smat, wmat, tab, roll, dt, ledger, cb, cbi, cbj, tables, scratch, box)  # (in place)
        counters[1] += 1
        # velocity Verlet: the accelerations and second half kick wait for the next step's start
        # (close_and_open) unless the state is looked at in between: the ledger, a check, the end
        if verlet and grouped and not ledger and not last and kstep < n_steps - 1 and (step + 1) % check_every != 0:
            pending = True
        else:
            P.accelerate_all(F, inv, grav, a, v, half, verlet, tables[1])   # (velocity Verlet: and the second half kick)
        if gear:
            P.gear_correct(RP, gc, af, c2, qf, vf, dt)
            R, RP = RP, R
        elif method == INTEG_SYMPLECTIC_EULER:
            P.kick_drift_all(qf, vf, af, dt, dt, tables[1])
            t += dt
        elif not verlet:
            P.euler_all(qf, vf, af, dt)
            t += dt
        if ledger:
            _book_step(v, weight, cb, cbi, cbj, start[ns], WK, roll, pw, prev, integ, half, None)   # (by row)
        step += 1
        done += 1
        if watch:                                    # (a check step, or the last)
            status = _checked(worst, q, v, overlap_acc, max_overlap, ledger, kin, integ, runaway)
            if status != DONE:
                break
    _leave(q, v, a, R, q3, v3, a3, R3)
    return status, done, t, start, J, H, tables


#: public name of :func:`_rows`, the serial contact loop over the sites ``i0 <= i < i1`` (the threaded
#: kernel's chunks and ``benchmarks/chunk_costs.py`` call it on a range of sites; its arguments are those of
#: :func:`forces` plus the range first and the destination tables last)
contact_rows = _rows

r"""The cell grid of the neighbour search, binned on Numba's threads: the serial grid's arrays, element for element.

The neighbour search (:func:`granular.engine.kernels.build_lists` and its threaded twin
:func:`granular.engine.parallel.build_lists`) first bins the points (site centres, or the spheres of
rough walls) into square cells of side at least ``cell`` (two largest radii and the skin), by a
*counting sort*: with :math:`c(a)` the cell of point :math:`a`,

.. math:: \mathrm{start}[c] = \#\{a : c(a) < c\}, \qquad
          \mathrm{items}[\mathrm{start}[c] \ldots \mathrm{start}[c + 1]) = \{a : c(a) = c\}
          \text{ in ascending } a,

so a site's candidates are the points of its cell and the 8 around it. Serially (:func:`serial_grid`,
which :func:`granular.engine.kernels._grid` and, in a periodic box, :func:`granular.engine.kernels._pgrid`
are) that is one pass for the bounds, one for the cells, a prefix sum over the cells and one scatter.
:func:`threaded_grid` does the same passes on ``parts`` threads, one helper each, and returns the **same
arrays** (both take the bounds of a slice from :func:`span_of` and a point's cell from :func:`point_cell`):

1. the bounds: each part the min / max of its slice of points, then the min / max of the parts (a
   min or a max is exact in any order);
2. the frame (origin, cell sides, ``nx`` x ``ny`` cells): :func:`grid_frame`, serially (a few
   operations), the serial grids' rule to the bit;
3. each part the cells of its slice of points (``cid``, int32);
4. the cells are cut into ``parts`` equal runs and each part **owns one run**: it reads every point's
   cell and counts those in its run (no two parts write one counter), then takes the prefix sum of
   its run's counts; the runs' totals are summed serially (``parts`` numbers) and each part adds the
   total of the runs before it. Integers: the exact ``start`` of the serial grid;
5. each part scatters the points of its run, reading the points in ascending order: within a cell
   they land in ascending order, as in the serial scatter.

Every pass is integer arithmetic or the serial grid's own float expressions on the same numbers, so
``start`` and ``items`` do not depend on ``parts`` (``tests/test_grid.py`` checks them against the
serial grids on random points, periodic or not, with empty cells, one part, and more parts than
cells). Each part reads all ``n`` cells in passes 4 and 5 (a streaming read of 4 n bytes) and writes
only its own: the work is ``2 n`` reads per part plus ``n / parts`` counts and writes, and the memory
is the serial grid's (no per-part histograms). Four parallel regions.

Its share of a step is small: on the 16 000-disk pour of ``benchmarks/threads_compare.py`` (a build
every ~50 steps) the serial grid takes about 60 us of a 0.9-1.1 ms threaded build, 250 us of about 4.5 ms
at 64 000 disks, and binning on two threads gains nothing measurable at these sizes (the four regions cost
about what the second thread saves; ``benchmarks/threads_phases.py`` measures each phase,
``benchmarks/results/threads_s17/``). It gives the same arrays and scales with the number of sites.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .numba_cache import key_caches

__all__ = ["box_axes", "grid_frame", "point_cell", "serial_grid", "site_grid", "span_of", "threaded_grid"]


@njit(cache=True, inline="always")
def box_axes(box):
    """The periodic axes of ``box`` (:func:`granular.engine.kernels.box_array`, or None): ``(px, py, Lx, Ly)``.

    ``px, py`` whether x, y are periodic; ``Lx, Ly`` the box's lengths (0.0 without a box). Shared by both
    neighbour builds (:func:`granular.engine.kernels.build_lists`, :func:`granular.engine.parallel.build_lists`)
    and :func:`granular.engine.parallel.seam_tables`.

    >>> import numpy as np
    >>> box_axes(np.array([0.0, 0.0, 10.0, 5.0, 1.0, 0.0]))
    (True, False, 10.0, 5.0)
    >>> box_axes(None)
    (False, False, 0.0, 0.0)
    """
    px = False
    py = False
    Lx = 0.0
    Ly = 0.0
    if box is not None:
        px = box[4] != 0.0
        py = box[5] != 0.0
        Lx = box[2]
        Ly = box[3]
    return px, py, Lx, Ly


@njit(cache=True)
def grid_frame(x0, y0, x1, y1, cell, max_cells, box):
    r"""The frame of a grid whose points span ``[x0, x1] x [y0, y1]``: ``(x0, y0, cell_x, cell_y, nx, ny)``.

    Without a ``box`` (None) the rule of :func:`granular.engine.kernels._grid`: square cells of side
    ``cell`` from the points' corner, :math:`n_x = \lfloor (x_1 - x_0)/\text{cell} \rfloor + 1` (and
    :math:`n_y`), the side doubled until :math:`n_x n_y \le` ``max_cells``. With a ``box``
    (:func:`granular.engine.kernels.box_array`) the rule of :func:`granular.engine.kernels._pgrid`: along
    a periodic axis of length :math:`L` the grid starts at the box's edge and has
    :math:`n = \lfloor L/\text{cell} \rfloor` cells of side :math:`L/n` (one cell if that is below 3).
    Those functions, and :func:`threaded_grid`, take their frame from here: one rule, so the same cells.

    >>> grid_frame(0.0, 0.0, 10.0, 4.0, 2.0, 100, None)
    (0.0, 0.0, 2.0, 2.0, 6, 3)
    >>> import numpy as np
    >>> grid_frame(0.5, 0.0, 9.5, 4.0, 2.0, 100, np.array([0.0, 0.0, 10.0, 5.0, 1.0, 0.0]))
    (0.0, 0.0, 2.0, 2.0, 5, 3)
    """
    if box is None:
        while True:
            nx = int((x1 - x0) / cell) + 1
            ny = int((y1 - y0) / cell) + 1
            if nx * ny <= max_cells:
                break
            cell *= 2.0
        return x0, y0, cell, cell, nx, ny
    px = box[4] != 0.0
    py = box[5] != 0.0
    if px:
        x0 = box[0]
    if py:
        y0 = box[1]
    while True:
        if px:
            nx = int(box[2] / cell)
            nx = nx if nx >= 3 else 1
            cx_ = box[2] / nx
        else:
            nx = int((x1 - x0) / cell) + 1
            cx_ = cell
        if py:
            ny = int(box[3] / cell)
            ny = ny if ny >= 3 else 1
            cy_ = box[3] / ny
        else:
            ny = int((y1 - y0) / cell) + 1
            cy_ = cell
        if nx * ny <= max_cells:
            break
        cell *= 2.0
    return x0, y0, cx_, cy_, nx, ny


@njit(cache=True, inline="always")
def span_of(p, a0, a1):
    """The bounds ``(x0, y0, x1, y1)`` of the points ``p[a0:a1]`` (``inf, inf, -inf, -inf`` for none): pass 1 of the
    grid, on one slice (:func:`serial_grid` the whole array, :func:`threaded_grid` one part's slice)."""
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    for a in range(a0, a1):
        x0 = min(x0, p[a, 0])
        y0 = min(y0, p[a, 1])
        x1 = max(x1, p[a, 0])
        y1 = max(y1, p[a, 1])
    return x0, y0, x1, y1


@njit(cache=True, inline="always")
def point_cell(px_, py_, x0, y0, cx_, cy_, nx, ny, box, perx, pery):
    r"""The cell ``cy nx + cx`` of the point ``(px_, py_)`` in the grid of frame ``(x0, y0, cx_, cy_, nx, ny)``.

    Without a ``box`` (None): :math:`c_x = \mathrm{int}((p_x - x_0)/c)`, clipped to ``[0, nx)`` (and :math:`c_y`); with a
    periodic ``box`` the floor, taken modulo ``nx`` along a periodic axis (``perx``, ``pery``: a site outside the
    box falls in its image's cell), clipped along the others. The one copy of these expressions: the serial and
    the threaded grid both call it, so the same cells to the bit.
    """
    if box is None:
        cx = int((px_ - x0) / cx_)
        cy = int((py_ - y0) / cy_)
        cx = min(max(cx, 0), nx - 1)
        cy = min(max(cy, 0), ny - 1)
    else:
        cx = int(math.floor((px_ - x0) / cx_))
        cy = int(math.floor((py_ - y0) / cy_))
        cx = cx % nx if perx else min(max(cx, 0), nx - 1)
        cy = cy % ny if pery else min(max(cy, 0), ny - 1)
    return cy * nx + cx


@njit(cache=True, inline="always")
def _periodic_flags(box):
    """``(perx, pery)``: which axes of ``box`` are periodic (False, False without a box)."""
    if box is None:
        return False, False
    return box[4] != 0.0, box[5] != 0.0


@njit(cache=True)
def serial_grid(p, n, cell, max_cells, box):
    """The cell grid of the ``n`` points ``p`` (n, 2) on one thread: ``(x0, y0, cell_x, cell_y, nx, ny, start, items)``.

    The passes of the module's text one after the other: the bounds (:func:`span_of`), the frame
    (:func:`grid_frame`), each point's cell (:func:`point_cell`), then a counting sort: the counts per cell,
    their prefix sum ``start`` (nx ny + 1,) and the scatter of the points in ascending order (``items``, int64).
    :func:`granular.engine.kernels._grid` (no ``box``) and :func:`granular.engine.kernels._pgrid` (a periodic
    ``box``) are this function; :func:`threaded_grid` the same passes on threads.

    >>> import numpy as np
    >>> p = np.array([[0.1, 0.1], [2.5, 0.2], [0.3, 0.4], [2.9, 2.9]])
    >>> g = serial_grid(p, 4, 1.0, 100, None)
    >>> g[4:6], g[6][[0, 1, 3]].tolist(), g[7].tolist()          # cell 0 holds points 0 and 2, cell 2 point 1
    ((3, 3), [0, 2, 3], [0, 2, 1, 3])
    """
    x0, y0, x1, y1 = span_of(p, 0, n)
    if n == 0:
        x0 = y0 = 0.0
        x1 = y1 = 0.0
    x0, y0, cx_, cy_, nx, ny = grid_frame(x0, y0, x1, y1, cell, max_cells, box)   # (the cells' rule, once)
    perx, pery = _periodic_flags(box)
    counts = np.zeros(nx * ny + 1, np.int64)
    cid = np.empty(n, np.int32)            # (a cell index: below 16 n + 64 cells)
    for a in range(n):
        c = point_cell(p[a, 0], p[a, 1], x0, y0, cx_, cy_, nx, ny, box, perx, pery)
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
    return x0, y0, cx_, cy_, nx, ny, counts, items


@njit(cache=True, parallel=True)
def _parts_span(p, n, parts):
    """Pass 1 on threads: each of ``parts`` slices' bounds (:func:`span_of`), then their min / max, ``(x0, y0, x1, y1)``
    (a min or a max is exact in any order; ``0, 0, 0, 0`` for no points)."""
    size = (n + parts - 1) // parts
    lo = np.full((parts, 2), np.inf)
    hi = np.full((parts, 2), -np.inf)
    for t in prange(parts):
        ax, ay, bx, by = span_of(p, min(t * size, n), min((t + 1) * size, n))
        lo[t, 0] = ax
        lo[t, 1] = ay
        hi[t, 0] = bx
        hi[t, 1] = by
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    for t in range(parts):
        x0 = min(x0, lo[t, 0])
        y0 = min(y0, lo[t, 1])
        x1 = max(x1, hi[t, 0])
        y1 = max(y1, hi[t, 1])
    if n == 0:
        x0 = y0 = 0.0
        x1 = y1 = 0.0
    return x0, y0, x1, y1


@njit(cache=True, parallel=True)
def _parts_cells(p, n, x0, y0, cx_, cy_, nx, ny, box, parts):
    """Pass 3 on threads: each point's cell (:func:`point_cell`), ``cid`` (n,) int32, a slice of points per part."""
    size = (n + parts - 1) // parts
    perx, pery = _periodic_flags(box)
    cid = np.empty(n, np.int32)
    for t in prange(parts):
        for a in range(min(t * size, n), min((t + 1) * size, n)):
            cid[a] = point_cell(p[a, 0], p[a, 1], x0, y0, cx_, cy_, nx, ny, box, perx, pery)
    return cid


@njit(cache=True, parallel=True)
def _runs_counted(cid, nc, parts):
    """Pass 4 on threads: part ``t`` owns the cells ``[t step, (t + 1) step)`` and counts its points there, then takes its
    run's prefix sum. Returns ``(counts, total, step)``: ``counts`` (nc + 1,) each run's running sums (``counts[c + 1]``
    the points of the run's cells up to ``c``), ``total`` (parts + 1,) the runs' totals summed serially (``total[t]``:
    the points in the runs before run ``t``). Integers: exact."""
    n = cid.shape[0]
    step = (nc + parts - 1) // parts
    counts = np.zeros(nc + 1, np.int64)
    total = np.zeros(parts + 1, np.int64)
    for t in prange(parts):
        c0 = min(t * step, nc)
        c1 = min((t + 1) * step, nc)
        for a in range(n):
            c = cid[a]
            if c0 <= c < c1:
                counts[c + 1] += 1
        for c in range(c0 + 1, c1):                   # (its run's prefix sum: counts[c0 + 1 .. c1])
            counts[c + 1] += counts[c]
        if c1 > c0:
            total[t + 1] = counts[c1]
    for t in range(parts):                            # the runs before each run
        total[t + 1] += total[t]
    return counts, total, step


@njit(cache=True, parallel=True)
def _runs_scattered(cid, nc, parts, counts, total, step):
    """Pass 5 on threads: each part moves its run's ``counts`` up by the runs before it (``counts`` becomes the serial
    ``start``) and scatters its run's points, read in ascending order (so ascending within a cell). Returns ``items``."""
    n = cid.shape[0]
    fill = np.empty(max(nc, 1), np.int64)
    items = np.empty(n, np.int64)
    for t in prange(parts):
        c0 = min(t * step, nc)
        c1 = min((t + 1) * step, nc)
        base = total[t]
        if c1 > c0:
            fill[c0] = base
        for c in range(c0 + 1, c1):
            fill[c] = counts[c] + base
        for c in range(c0, c1):
            counts[c + 1] += base
        for a in range(n):
            c = cid[a]
            if c0 <= c < c1:
                items[fill[c]] = a
                fill[c] += 1
    return items


@njit(cache=True)
def threaded_grid(p, n, cell, max_cells, box, parts):
    """The cell grid of the ``n`` points ``p`` (n, 2), binned on ``parts`` threads: ``(x0, y0, cell_x, cell_y, nx, ny,
    start, items)``.

    The grid of :func:`serial_grid` (:func:`granular.engine.kernels._grid` with ``box`` None, then ``cell_x ==
    cell_y``; :func:`granular.engine.kernels._pgrid` with a periodic ``box``), the same numbers and arrays element
    for element: ``start`` (nx ny + 1,) int64, the cell ``c = cy nx + cx`` holding the points
    ``items[start[c]:start[c + 1]]`` (int64) in ascending order. ``parts`` (at least 1; the thread count
    of the caller) changes only who does the work. The passes of the module's text, one helper each:
    :func:`_parts_span` (1), :func:`grid_frame` (2), :func:`_parts_cells` (3), :func:`_runs_counted` (4),
    :func:`_runs_scattered` (5).

    >>> import numpy as np
    >>> p = np.array([[0.1, 0.1], [2.5, 0.2], [0.3, 0.4], [2.9, 2.9]])
    >>> x0, y0, cx, cy, nx, ny, start, items = threaded_grid(p, 4, 1.0, 100, None, 2)
    >>> (nx, ny), start[[0, 1, 3]].tolist(), items.tolist()    # cell 0 holds points 0 and 2, cell 2 point 1
    ((3, 3), [0, 2, 3], [0, 2, 1, 3])
    """
    parts = max(1, parts)
    x0, y0, x1, y1 = _parts_span(p, n, parts)
    x0, y0, cx_, cy_, nx, ny = grid_frame(x0, y0, x1, y1, cell, max_cells, box)
    cid = _parts_cells(p, n, x0, y0, cx_, cy_, nx, ny, box, parts)
    counts, total, step = _runs_counted(cid, nx * ny, parts)
    items = _runs_scattered(cid, nx * ny, parts, counts, total, step)
    return x0, y0, cx_, cy_, nx, ny, counts, items


@njit(cache=True)
def site_grid(x, cell, box, parts):
    """The sites' grid of the neighbour search: :func:`threaded_grid` of the sites ``x`` (n_sites, 2) with cells of side
    at least ``cell``, at most ``4 n + 64`` cells (``16 n + 64`` in a periodic ``box``, which the grid spans).

    Returns ``(x0, y0, cell_x, cell_y, nx, ny, start, items)``. The choice that
    :func:`granular.engine.kernels.build_lists` makes between ``_grid`` and ``_pgrid`` (it mirrors that choice;
    all three take their frame from :func:`grid_frame`), so the same grid, element for element.

    >>> import numpy as np
    >>> x = np.array([[0.5, 0.5], [3.5, 0.5]])
    >>> site_grid(x, 1.0, np.array([0.0, 0.0, 4.0, 1.0, 1.0, 0.0]), 2)[4:6]   # 4 cells across the periodic x
    (4, 1)
    """
    n = x.shape[0]
    if box is not None:
        return threaded_grid(x, n, cell, 16 * n + 64, box, parts)
    return threaded_grid(x, n, cell, 4 * n + 64, None, parts)


#: the disk cache of this module's compiled functions, keyed by the sources of the modules they call too
#: (:mod:`granular.engine.numba_cache`: else an edit there would leave stale machine code here)
_CACHE_KEYS = key_caches(globals())

r"""Conformance check for a wall: its own geometry against the primitives the compiled engine runs it by.

The numpy and reference engines ask a wall for its :meth:`~granular.walls.Wall.candidates` and
:meth:`~granular.walls.Wall.geometry`; the compiled engine builds its kernels' spheres and segments from
its :meth:`~granular.walls.Wall.primitives` (:func:`~granular.walls.primitives_of`). The two must describe
the same wall, element for element, or the engines disagree. :func:`check_wall` puts random sites
around the wall at several times and compares the wall's answers with those of its primitives
(:meth:`WallPrimitives.candidates <granular.walls.WallPrimitives.candidates>` and
:meth:`~granular.walls.WallPrimitives.geometry`, the NumPy form of what the kernels compute).

Example
-------
>>> from granular import RoughWall
>>> from granular.walls import Rotation
>>> report = check_wall(RoughWall((0.0, 0.0), (10.0, 0.0), diameter=0.5, motion=Rotation((5.0, 0.0), 0.3)))
>>> report["runs_compiled"], report["pairs"] > 0, report["geometry_error"] < 1e-12
(True, True, True)
"""

from __future__ import annotations

import numpy as np

from ..errors import ConformanceError

__all__ = ["check_wall"]

_FIELDS = ("nx", "ny", "distance", "overlap", "radius_j", "px", "py")


def check_wall(wall, *, seed: int = 0, n_sites: int = 400, times=(0.0, 0.7, 1.9), rtol: float = 1e-12) -> dict:
    """Check that ``wall``'s own candidates and geometry are those of its primitives; report what was compared.

    Sites of random radii are scattered over the wall's bounding box (padded) at each time in ``times``;
    with a skin of a tenth of the mean radius the wall's candidate pairs must equal its primitives'
    (the same sites and elements, sorted by site then element, elements below ``n_elements``) and the
    geometry of every pair (normal, distance, overlap, partner radius, contact point) must agree to
    ``rtol`` of the wall's size. A wall without primitives (:func:`~granular.walls.primitives_of` gives
    a reason) runs on the numpy engine only: its candidates are checked for order and range, and
    ``runs_compiled`` is False with the reason in ``why``.

    Returns
    -------
    dict
        ``runs_compiled`` (bool), ``why`` (str, empty when it runs compiled), ``pairs`` (pairs compared
        over all times) and ``geometry_error`` (largest difference relative to the wall's size).

    Raises
    ------
    ConformanceError
        (an ``AssertionError``) naming the time, the pairs or the quantity that disagrees.
    """
    from ..walls import primitives_of
    prims = primitives_of(wall)
    name = f"check_wall: {type(wall).__name__} {wall.name!r}"
    pts = np.asarray(wall.element_positions(0.0), dtype=np.float64).reshape(2, -1)
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    size = float(max(np.hypot(*(hi - lo)), 1e-300))
    pad = 0.15 * size + (0.0 if isinstance(prims, str) or not prims.n_spheres else float(prims.radii.max()))
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(lo[0] - pad, hi[0] + pad, n_sites), rng.uniform(lo[1] - pad, hi[1] + pad, n_sites)
    radius = rng.uniform(0.02, 0.08, n_sites) * size
    skin = 0.1 * float(radius.mean())
    pairs, worst = 0, 0.0
    for t in times:
        site, elem = (np.asarray(a, np.int64) for a in wall.candidates(x, y, radius, skin, t))
        order = np.lexsort((elem, site))
        if not (np.array_equal(order, np.arange(site.shape[0])) and (elem.size == 0 or (
                elem.min() >= 0 and elem.max() < wall.n_elements))):
            raise ConformanceError(f"{name}: at t = {t} the candidates must be sorted by site then element, with "
                                   f"elements in [0, n_elements = {wall.n_elements}); got elements "
                                   f"{np.unique(elem).tolist()!r:.80}")
        if isinstance(prims, str):
            continue
        s2, e2 = prims.candidates(wall.motion, x, y, radius, skin, t)
        if not (np.array_equal(site, s2) and np.array_equal(elem, e2)):
            mine = set(zip(site.tolist(), elem.tolist()))
            theirs = set(zip(s2.tolist(), e2.tolist()))
            raise ConformanceError(f"{name}: at t = {t} the wall's candidate pairs differ from its primitives': "
                                   f"{len(mine - theirs)} only the wall's (e.g. {sorted(mine - theirs)[:3]}), "
                                   f"{len(theirs - mine)} only the primitives' (e.g. {sorted(theirs - mine)[:3]}); "
                                   "the compiled engine would run another wall than the numpy engine")
        g, h = wall.geometry(site, elem, x, y, radius, t), prims.geometry(wall.motion, site, elem, x, y, radius, t)
        for field in _FIELDS:
            a, b = np.asarray(getattr(g, field), np.float64), np.asarray(getattr(h, field), np.float64)
            with np.errstate(invalid="ignore"):                  # (inf - inf where both partners are flat)
                diff = np.abs(np.where(np.isinf(a) & (a == b), 0.0, a - b))
            diff = np.where(np.isnan(diff), np.inf, diff)
            d = float(np.max(diff, initial=0.0))
            scale = 1.0 if field in ("nx", "ny") else size
            if not d <= rtol * scale:
                k = int(np.argmax(diff))
                raise ConformanceError(f"{name}: at t = {t} the {field} of pair (site {site[k]}, element {elem[k]}) "
                                       f"is {a[k]!r} from the wall and {b[k]!r} from its primitives (allowed "
                                       f"{rtol:g} x {scale:.3g}); make primitives() describe the geometry")
            worst = max(worst, d / scale)
        pairs += int(site.shape[0])
    return {"runs_compiled": not isinstance(prims, str), "why": prims if isinstance(prims, str) else "",
            "pairs": pairs, "geometry_error": worst}

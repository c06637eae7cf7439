r"""Figures of measured fields: a coarse-grained field as a map, a wall's load profile, the pile-stress figure.

:func:`draw_field` draws one field of :class:`~granular.analysis.coarse_grain.CoarseGrainedFields`
(pressure, shear stress, density, speed, a stress component, or any ``(ny, nx)`` array) as a colour
map with its axes in units and a labelled colour bar; :func:`draw_wall_profile` draws a
:class:`~granular.analysis.wall_forces.WallLoadProfile`; :func:`figure_pile_stress` puts the
pressure map of a pile over the floor's normal-force profile (the figure of the how-to
*Measure stresses and wall forces*).

Example
-------
>>> import numpy as np
>>> from granular import Simulation, Disk, LinearSpringDashpot
>>> from granular.analysis.coarse_grain import coarse_grain
>>> from granular.plotting import pyplot
>>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.0), gravity=(0.0, 0.0))
>>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [0.99, 0.0]])
>>> g = np.linspace(-2.0, 3.0, 51)
>>> cg = coarse_grain(sim, g, g - 0.5, 0.4)
>>> fig, ax = pyplot().subplots()
>>> mesh = draw_field(ax, cg, "pressure", unit="d", stress_label="N/m")
>>> ax.get_xlabel(), mesh.colorbar.ax.get_ylabel()
('x / d', 'pressure p / (N/m)')
>>> pyplot().close(fig)
"""

from __future__ import annotations

import numpy as np

from .errors import GranularError

__all__ = ["draw_field", "draw_wall_profile", "figure_pile_stress", "FIELD_QUANTITIES"]

#: the named quantities of :func:`draw_field`: (label, kind) with kind "stress", "density" or "speed"
FIELD_QUANTITIES = {
    "pressure": ("pressure p", "stress"), "shear": ("shear stress τ", "stress"),
    "sxx": ("σ_xx", "stress"), "syy": ("σ_yy", "stress"), "sxy": ("σ_xy", "stress"),
    "contact_pressure": ("contact pressure", "stress"), "kinetic_pressure": ("kinetic pressure", "stress"),
    "density": ("density ρ", "density"), "speed": ("speed |V|", "speed"),
}


def _quantity(fields, quantity):
    if not isinstance(quantity, str):
        a = np.asarray(quantity, float)
        if a.shape != fields.density.shape:
            raise GranularError(f"draw_field: an array quantity must have the grid's shape {fields.density.shape} "
                                f"(ny, nx), got {a.shape}")
        return a, "field", "stress"
    if quantity not in FIELD_QUANTITIES:
        raise GranularError(f"draw_field: quantity must be one of {sorted(FIELD_QUANTITIES)} or an (ny, nx) array, "
                            f"got {quantity!r}")
    s = fields.stress
    val = {"pressure": lambda: fields.pressure, "shear": lambda: fields.shear, "sxx": lambda: s[0, 0],
           "syy": lambda: s[1, 1], "sxy": lambda: 0.5 * (s[0, 1] + s[1, 0]),
           "contact_pressure": lambda: 0.5 * (fields.contact_stress[0, 0] + fields.contact_stress[1, 1]),
           "kinetic_pressure": lambda: 0.5 * (fields.kinetic_stress[0, 0] + fields.kinetic_stress[1, 1]),
           "density": lambda: fields.density, "speed": lambda: fields.speed}[quantity]()
    label, kind = FIELD_QUANTITIES[quantity]
    return val, label, kind


def draw_field(ax, fields, quantity="pressure", *, scale: float = 1.0, unit: str | None = None,
               stress_unit: float = 1.0, stress_label: str | None = None, cmap: str = "magma_r",
               colorbar: bool = True, min_density: float = 0.0, vmin=None, vmax=None):
    r"""Draw one coarse-grained field on ``ax`` as a colour map; returns the ``QuadMesh`` (its ``.colorbar`` set).

    Parameters
    ----------
    ax : matplotlib Axes
    fields : CoarseGrainedFields
    quantity : str or (ny, nx) array, default "pressure"
        One of :data:`FIELD_QUANTITIES` (``"pressure"``, ``"shear"``, ``"sxx"``, ``"syy"``, ``"sxy"``,
        ``"contact_pressure"``, ``"kinetic_pressure"``, ``"density"``, ``"speed"``) or an array.
    scale : float, default 1
        Divides every length (pass sigma to draw in grain diameters).
    unit : str, optional
        The length unit after ``scale``, for the axis labels (default "σ" if ``scale`` != 1, else
        "length unit").
    stress_unit : float, default 1
        Divides stress values (pass e.g. :math:`\rho_{2D} g H` to read them in units of the hydrostatic
        pressure); ``stress_label`` names that unit on the colour bar.
    min_density : float, default 0
        Leave blank the grid points where :math:`\rho \le` this (the air above a pile).
    vmin, vmax : float, optional
        Colour range.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise GranularError(f"draw_field: scale must be a positive length, got {scale!r}")
    val, label, kind = _quantity(fields, quantity)
    val = np.array(val, float)
    if kind == "stress":
        val = val / stress_unit
    val = np.ma.masked_where(fields.density <= min_density, val)
    mesh = ax.pcolormesh(fields.x / scale, fields.y / scale, val, cmap=cmap, shading="nearest", vmin=vmin,
                         vmax=vmax, rasterized=True)
    unit = unit if unit is not None else ("σ" if scale != 1.0 else "length unit")
    ax.set_xlabel(f"x / {unit}")
    ax.set_ylabel(f"y / {unit}")
    ax.set_aspect("equal")
    mesh.colorbar = None
    if colorbar:
        cb = ax.figure.colorbar(mesh, ax=ax, shrink=0.85)
        if kind == "stress":
            name = f"{label} / ({stress_label})" if stress_label else f"{label} [force/length]"
        else:
            name = label
        cb.ax.set_ylabel(name)
        mesh.colorbar = cb
    return mesh


def draw_wall_profile(ax, profile, *, scale: float = 1.0, unit: str | None = None, stress_unit: float = 1.0,
                      stress_label: str | None = None, tangential: bool = False, label: str | None = None, **kw):
    r"""Draw a wall's load profile (:func:`~granular.analysis.wall_forces.wall_load_profile`) as steps.

    The x axis is the arc length along the wall (divided by ``scale``), the y axis the normal force per
    length (and the tangential one, dashed, with ``tangential=True``), divided by ``stress_unit``.
    Returns the line of the normal profile.
    """
    e = profile.edges / scale
    line = ax.stairs(profile.normal / stress_unit, e, label=label or "normal", **kw)
    if tangential:
        ax.stairs(profile.tangential / stress_unit, e, linestyle="--", label="tangential")
    unit = unit if unit is not None else ("σ" if scale != 1.0 else "length unit")
    ax.set_xlabel(f"position along the wall s / {unit}")
    ax.set_ylabel(f"force per length / ({stress_label})" if stress_label else "force per length [force/length]")
    return line


def figure_pile_stress(sim, path=None, *, width: float, spacing: float | None = None, floor: str = "floor",
                       bin_width: float | None = None, scale: float = 1.0, unit: str | None = None,
                       kernel: str = "lucy", xlim=None, title: str | None = None):
    r"""The pressure map of a pile (coarse-grained, width ``width``) above its floor's normal-force profile.

    Top: :func:`draw_field` of the pressure over the grains (outlined), blank where there are none,
    with the colour bar above it. Bottom: the floor's normal force per length in bins of
    ``bin_width`` (default two mean site diameters; :func:`~granular.analysis.wall_forces.wall_load_profile`),
    with the mean over the loaded bins dashed. The two panels share the x axis (world x, divided by
    ``scale``; the floor must be horizontal). Stresses are drawn in units of :math:`m g / d` (the mean
    grain weight over the mean site diameter). ``xlim`` (in units of ``scale``) limits the view, e.g.
    to the heap without the few grains that ran away. Saved to ``path`` if given; returns the figure.
    """
    from .analysis.coarse_grain import coarse_grain
    from .analysis.wall_forces import wall_forces, wall_load_profile
    from .plotting import pyplot, snapshot

    plt = pyplot()
    st = sim.state
    snap = snapshot(sim)
    xs, ys, rs = (np.asarray(snap[k], float) for k in ("x", "y", "r"))
    h = spacing if spacing is not None else width / 3.0
    x_lo, x_hi = xs.min() - rs.max() - width, xs.max() + rs.max() + width
    if xlim is not None:
        x_lo, x_hi = max(x_lo, xlim[0] * scale), min(x_hi, xlim[1] * scale)
    x = np.arange(x_lo, x_hi + h, h)
    y = np.arange(max(ys.min() - rs.max() - width, -width), ys.max() + rs.max() + width + h, h)
    cg = coarse_grain(sim, x, y, width, kernel=kernel)
    g = float(np.hypot(*sim.gravity))
    d = 2.0 * float(np.mean(st.site_radius))
    m = float(np.mean(st.mass[~st.fixed]))
    unit_stress = m * g / d if g > 0 else 1.0
    view = (x[0] / scale, x[-1] / scale) if xlim is None else tuple(xlim)
    aspect = (y[-1] - y[0]) / max(view[1] * scale - view[0] * scale, 1e-300)
    fig, (a0, a1) = plt.subplots(2, 1, sharex=True, figsize=(8.0, 1.8 + 2.3 + 6.6 * min(aspect, 1.5)),
                                 gridspec_kw={"height_ratios": [max(6.6 * min(aspect, 1.5), 0.8), 1.8]},
                                 constrained_layout=True)
    mesh = draw_field(a0, cg, "pressure", scale=scale, unit=unit, stress_unit=unit_stress, colorbar=False,
                      min_density=0.05 * float(cg.density.max()))
    a0.set_aspect("equal", adjustable="datalim")
    cb = fig.colorbar(mesh, ax=a0, location="top", shrink=0.6, aspect=40)
    cb.ax.set_xlabel("pressure p / (m g / d)", fontsize=9)
    mesh.colorbar = cb
    from matplotlib.collections import EllipseCollection
    a0.add_collection(EllipseCollection(2 * rs / scale, 2 * rs / scale, 0.0, units="xy",
                                        offsets=np.column_stack([xs, ys]) / scale, offset_transform=a0.transData,
                                        facecolors="none", edgecolors="0.3", linewidths=0.3, alpha=0.6))
    a0.set_title(title or f"pressure of {st.n_bodies} grains, coarse-grained ({kernel}, w = {width / scale:.3g})",
                 fontsize=10)
    bw = bin_width if bin_width is not None else 2.0 * d
    w = sim.wall(floor)
    e = np.asarray(w.element_positions(sim.t), float)
    n_bins = max(1, int(np.ceil(np.ptp(e[0]) / bw)))
    prof = wall_load_profile(sim, floor, bins=n_bins)
    xe = (prof.origin[0] + prof.tangent_axis[0] * prof.edges) / scale     # the floor's bins in world x
    load = prof.normal
    if xe[0] > xe[-1]:
        xe, load = xe[::-1], load[::-1]
    a1.stairs(load / unit_stress, xe, color="C0", label=f"floor: normal force per length (bins of {bw / scale:.3g})")
    N = wall_forces(sim)[floor].normal
    loaded = prof.normal > 0
    span = float(np.diff(prof.edges)[loaded].sum()) if loaded.any() else float(prof.edges[-1] - prof.edges[0])
    a1.axhline(N / span / unit_stress, color="C3", ls="--", lw=1,
               label=f"mean over the loaded floor: {N / span / unit_stress:.3g} m g / d")
    a0.set_xlim(*view)
    a1.set_xlabel(a0.get_xlabel())
    a0.set_xlabel("")
    a1.set_ylabel("floor load / (m g / d)")
    a1.legend(fontsize=8, frameon=False, loc="upper right")
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig

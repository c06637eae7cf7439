"""Render the OVITO pictures of docs/how-to/look-at-a-run-in-ovito.md, headless (OVITO's Tachyon renderer, no GPU).

    granular repose --trajectory 1000 --out out/          # the paper's scene: out/trajectory.gsd
    python docs/figures/make_ovito.py out/trajectory.gsd   # -> docs/figures/ovito_pile_{body,force}.png

Needs ``pip install "granular[ovito]"``. The picture: the last frame (the pile), sites coloured by
body, wall spheres grey, the contact network as bonds whose colour and width follow the normal force.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def render(path, out, *, frame=-1, by="body", size=(1600, 480)):
    """Render ``frame`` of the trajectory ``path`` to the PNG ``out``; ``by="body"`` or ``"force"``.

    ``"body"``: sites coloured by body (the two disks of a dimer share a colour), walls grey.
    ``"force"``: sites as small dots, the contacts as bonds, colour and width by the normal force.
    The camera frames the grains (not the whole floor).
    """
    from ovito.io import import_file
    from ovito.modifiers import ColorCodingModifier
    from ovito.vis import TachyonRenderer, Viewport

    pipeline = import_file(str(path))
    k = frame % pipeline.source.num_frames

    def style(frame_index, data):                      # a Python modifier: colours, transparency, bond widths
        body = np.asarray(data.particles["particles_body"])
        golden = np.mod(body * 0.618034, 1.0)
        rgb = np.column_stack([0.25 + 0.6 * golden, 0.45 + 0.4 * np.mod(golden + 0.33, 1.0), 0.85 - 0.5 * golden])
        rgb[body < 0] = 0.5
        if by == "force":                              # (a per-particle Color would hide the bonds' colours)
            types = data.particles_.particle_types_
            for t in types.types:
                types.make_mutable(t).color = (0.5, 0.5, 0.5) if t.name.startswith("wall_") else (0.85, 0.85, 0.85)
            radius = np.array(data.particles["Radius"])      # sites as small dots, so that the bonds show
            radius[body >= 0] *= 0.3
            data.particles_.create_property("Radius", data=radius)
        else:
            data.particles_.create_property("Color", data=rgb)
        bonds = data.particles.bonds
        if bonds is not None and bonds.count:
            fn = np.asarray(bonds["normal_force"])
            r = float(np.asarray(data.particles["Radius"])[body < 0].max()) if np.any(body < 0) else 1.0
            w = 0.6 * r * np.sqrt(np.maximum(fn, 0) / fn.mean())
            data.particles_.bonds_.create_property("Width", data=np.clip(w, 0.05 * r, 1.0 * r))

    pipeline.modifiers.append(style)
    if by == "force":                                  # magma, reversed (start > end): weak light, strong dark
        fmax = float(np.max(np.asarray(pipeline.source.compute(k).particles.bonds["normal_force"])))
        pipeline.modifiers.append(ColorCodingModifier(operate_on="bonds", property="normal_force",
                                                      gradient=ColorCodingModifier.Magma(),
                                                      start_value=0.8 * fmax, end_value=0.0))
    data = pipeline.compute(k)
    pipeline.add_to_scene()
    bonds = data.particles.bonds
    if bonds is not None:
        bonds.vis.enabled = by == "force"
        bonds.vis.width = 0.1 * float(np.asarray(data.particles["Radius"]).max())   # (where no Width is given)
    data.cell.vis.enabled = False
    # frame the grains: their bounding box, with a margin of 2 diameters
    body = np.asarray(data.particles["particles_body"])
    pos = np.asarray(data.particles.positions)[body >= 0]
    d = 2.0 * float(np.asarray(data.particles["Radius"])[body >= 0].max()) / (0.3 if by == "force" else 1.0)
    lo, hi = pos.min(axis=0) - 2 * d, pos.max(axis=0) + 2 * d
    vp = Viewport(type=Viewport.Type.Top)
    vp.camera_pos = (float(0.5 * (lo[0] + hi[0])), float(0.5 * (lo[1] + hi[1])), 10.0 * d)   # above the plane
    vp.camera_dir = (0, 0, -1)
    vp.fov = 0.5 * float(max(hi[1] - lo[1], (hi[0] - lo[0]) * size[1] / size[0]))   # half the visible height
    vp.render_image(filename=str(out), size=size, frame=k, background=(1.0, 1.0, 1.0),
                    renderer=TachyonRenderer(ambient_occlusion=False, shadows=False, antialiasing_samples=8))
    pipeline.remove_from_scene()
    return out


if __name__ == "__main__":
    src = sys.argv[1] if len(sys.argv) > 1 else "out/trajectory.gsd"
    for by in ("body", "force"):
        print(render(src, Path(__file__).with_name(f"ovito_pile_{by}.png"), by=by))

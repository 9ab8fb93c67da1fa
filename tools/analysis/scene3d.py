"""The scene at a time in 3-D (pyvista, imported on first use): renders and VTK files.

Containers come from `/scene` and their poses from `/liquid/containers`; the liquid body is the
cavity clipped at the level plane, coloured with the container's average colour from
`/colour/summary` (the scene's colour before the first summary).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from liquidlab.nodes.liquid import geometry as geo

from .load import Run

GLASS = (0.8, 0.9, 1.0)


def _pyvista():
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # headless, no X server
    import pyvista as pv

    pv.OFF_SCREEN = True
    pv.global_theme.multi_samples = 0  # no MSAA: much faster on a software renderer
    return pv


def polydata(poly: geo.Polyhedron, skip_mouth: bool = False):
    """A pyvista PolyData of a polyhedron's faces (without the open mouth if asked)."""
    pv = _pyvista()
    faces = [f for i, f in enumerate(poly.faces) if not (skip_mouth and i == poly.mouth)]
    return pv.PolyData(poly.vertices.copy(), np.hstack([[len(f), *f] for f in faces]).astype(np.int64))


def bodies(run: Run, t: float) -> list[dict]:
    """Per container at time t: name, glass (cavity in the world), liquid solid (or None), colour."""
    scene, state = run.scene(), run.at("/liquid/containers", t)
    if scene is None or state is None:
        return []
    summary = run.at("/colour/summary", t)
    colours = {c.name: np.asarray(c.average) for c in summary.containers} if summary else {}
    specs = {c.name: c for c in scene.containers}
    out = []
    for c in state.containers:
        spec = specs.get(c.name)
        if spec is None:
            continue
        cav = geo.transformed(geo.cavity(spec), geo.quat_to_matrix(c.orientation), c.base)
        liquid = geo.clip_below(cav, c.level_y) if c.volume > 0 else None
        out.append({"name": c.name, "glass": cav, "liquid": liquid, "volume": c.volume,
                    "colour": colours.get(c.name, np.asarray(spec.colour))})
    return out


def render(run: Run, t: float, path: Path, size: tuple[int, int] = (480, 360)) -> Path:
    """An off-screen PNG of the scene at t: translucent glass, opaque coloured liquid, a floor."""
    pv = _pyvista()
    plotter = pv.Plotter(off_screen=True, window_size=size)
    plotter.set_background("white")
    for b in bodies(run, t):
        plotter.add_mesh(polydata(b["glass"], skip_mouth=True), color=GLASS, opacity=0.25)
        if b["liquid"] is not None and len(b["liquid"].faces) >= 4:
            plotter.add_mesh(polydata(b["liquid"]), color=tuple(b["colour"][:3]), lighting=False)
    plotter.add_text(f"t = {t:.2f} s", font_size=10, color="black")
    plotter.camera_position = [(0.0, 0.45, 0.9), (0.0, 0.1, 0.0), (0.0, 1.0, 0.0)]
    plotter.screenshot(str(path))
    plotter.close()
    return path


def export_vtk(run: Run, times: list[float], directory: Path) -> Path:
    """Liquid bodies at `times` as liquid_NNNN.vtp (cell data: container, colour) and a ParaView .pvd."""
    directory.mkdir(parents=True, exist_ok=True)
    entries = []
    for i, t in enumerate(times):
        mesh = liquid_mesh(run, t)
        name = f"liquid_{i:04d}.vtp"
        mesh.save(str(directory / name))
        entries.append(f'    <DataSet timestep="{t:.6f}" file="{name}"/>')
    pvd = directory / "liquid.pvd"
    pvd.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                   + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    return pvd


def liquid_mesh(run: Run, t: float):
    """All liquid bodies at t in one PolyData, with per-cell `container` index and `colour` (RGBA)."""
    pv = _pyvista()
    points, faces, container, colour = [], [], [], []
    for index, b in enumerate(bodies(run, t)):
        if b["liquid"] is None or len(b["liquid"].faces) < 4:
            continue
        offset = sum(len(p) for p in points)
        points.append(b["liquid"].vertices)
        for f in b["liquid"].faces:
            faces.append([len(f), *(f + offset)])
            container.append(index)
            colour.append(b["colour"][:4])
    if not points:
        return pv.PolyData()
    mesh = pv.PolyData(np.vstack(points), np.hstack(faces).astype(np.int64))
    mesh.cell_data["container"] = np.array(container, dtype=np.int32)
    mesh.cell_data["colour"] = np.array(colour, dtype=np.float32)
    return mesh

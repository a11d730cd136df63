"""Quick shaded pictures of meshes and rigs (matplotlib, Agg, no window).

:func:`render_mesh` draws one mesh as flat-shaded triangles: projected orthographically,
sorted back to front (painter's algorithm) and lit with Lambert shading. Triangles facing
away from the camera are drawn dark, so openings (mouth, eyes) show a dark inside.
:func:`contact_sheet` poses a DNA's meshes at named expressions and lays the pictures out in
a labelled grid PNG.

Axes are MetaHuman's (y up, the face looking along +z); ``view`` turns the camera about +y.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Mapping, Optional, Sequence, Union

import numpy as np

from dnarig.dna.io import atomic_write

__all__ = ["render_mesh", "render_poses", "contact_sheet", "VIEWS"]

#: named camera azimuths (degrees about +y; 0 looks at the face from the front)
VIEWS = {"front": 0.0, "left": 90.0, "right": -90.0, "three-quarter": 35.0}
_SKIN = (0.87, 0.69, 0.58)
_SCLERA = (0.95, 0.94, 0.92)
_IRIS = (0.25, 0.42, 0.55)
_PUPIL = (0.05, 0.05, 0.06)
_INSIDE = (0.23, 0.07, 0.07)


def _figure(width: float, height: float):
    """A matplotlib figure of ``width x height`` pixels on its own Agg canvas (no pyplot, so
    no global backend state is touched), or a clear error without matplotlib."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("dnarig.mesh.render needs matplotlib: pip install 'dnarig[demo]'") from exc
    fig = Figure(figsize=(width / 100.0, height / 100.0), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _camera(view: Union[str, float]) -> np.ndarray:
    """Rows: screen right, screen up, towards the camera, for a camera azimuth."""
    az = np.radians(VIEWS[view] if isinstance(view, str) else float(view))
    toward = np.array([np.sin(az), 0.0, np.cos(az)])
    right = np.array([np.cos(az), 0.0, -np.sin(az)])
    return np.stack([right, [0.0, 1.0, 0.0], toward])


def render_mesh(positions: np.ndarray, triangles: np.ndarray, path: Optional[Union[str, os.PathLike]] = None, *,
                size: tuple = (320, 400), view: Union[str, float] = "front", colors: Optional[np.ndarray] = None,
                bounds: Optional[tuple] = None, background: Sequence[float] = (1.0, 1.0, 1.0),
                light: Sequence[float] = (0.35, 0.45, 1.0)) -> np.ndarray:
    """A shaded picture ``(H, W, 3) uint8`` of ``positions (V, 3)`` over ``triangles (T, 3)``.

    ``colors``: RGB in [0, 1] per vertex ``(V, 3)`` or else per triangle ``(T, 3)`` (default
    skin tone). ``bounds``:
    ``(xmin, xmax, ymin, ymax)`` in screen units (the camera's right/up), to frame several
    pictures alike; default fits the mesh. ``light``: direction towards the light in camera
    space (x right, y up, z towards the viewer). With ``path`` the picture is also written
    there as a PNG (atomically)."""
    fig = _figure(*size)
    from matplotlib.collections import PolyCollection

    cam = _camera(view)
    p = np.asarray(positions, np.float64) @ cam.T
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    corners = p[tri]  # (T, 3, 3)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1)
    ok = length > 0
    corners, normal, tri = corners[ok], normal[ok] / length[ok, None], tri[ok]
    if colors is None:
        base = np.broadcast_to(np.asarray(_SKIN), (len(tri), 3))
    else:
        c = np.asarray(colors, np.float64)
        base = c[tri].mean(axis=1) if len(c) == len(p) else c[ok]
    lit = np.asarray(light, np.float64) / np.linalg.norm(light)
    facing = normal[:, 2] > 0
    smooth = _corner_normals(p, tri)
    lambert = np.clip(np.einsum("tj,j->t", np.where((np.einsum("tj,tj->t", smooth, normal) > 0)[:, None],
                                                     smooth, normal), lit), 0.0, 1.0)
    shade = np.where(facing, 0.28 + 0.72 * lambert, 0.0)[:, None]
    rgb = np.where(facing[:, None], base * shade, np.asarray(_INSIDE) * (0.6 + 0.4 * np.abs(normal[:, 2:3])))
    order = np.argsort(corners[:, :, 2].mean(axis=1), kind="stable")  # farthest first
    if bounds is None:
        lo, hi = p[:, :2].min(axis=0), p[:, :2].max(axis=0)
        bounds = (lo[0], hi[0], lo[1], hi[1])
    ax = fig.add_axes((0, 0, 1, 1))
    fig.patch.set_facecolor(background)
    _frame(ax, bounds, size[0] / size[1])
    colors_sorted = np.clip(rgb[order], 0.0, 1.0)
    ax.add_collection(PolyCollection(corners[order, :, :2], facecolors=colors_sorted, edgecolors=colors_sorted,
                                     linewidths=0.35, antialiaseds=False))
    ax.axis("off")
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    if path is not None:
        _write_png(image, path)
    return image


def _corner_normals(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Per triangle, the mean of its corners' area-weighted vertex normals (unit): shading
    with these hides the facets of a smooth surface."""
    from dnarig.mesh.deform import vertex_normals
    n = vertex_normals(p, tri).astype(np.float64)[tri].sum(axis=1)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _frame(ax, bounds: tuple, aspect: float) -> None:
    """Axis limits showing ``bounds`` (with a margin) at equal scale for a ``w / h`` picture."""
    x0, x1, y0, y1 = bounds
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    half_h = max((y1 - y0) / 2, (x1 - x0) / 2 / aspect) * 1.05
    ax.set_xlim(cx - half_h * aspect, cx + half_h * aspect)
    ax.set_ylim(cy - half_h, cy + half_h)


def _write_png(image: np.ndarray, path: Union[str, os.PathLike]) -> None:
    from matplotlib.image import imsave
    buf = io.BytesIO()
    imsave(buf, image, format="png")
    atomic_write(path, buf.getvalue())


# ---------------------------------------------------------------------------------- rigs

def _mesh_colors(name: str, rest: np.ndarray) -> np.ndarray:
    """Per-vertex colours: eyes get sclera, iris and pupil around their most frontal point
    (+z from the eyeball centre), everything else skin."""
    if "eye" not in name.lower():
        return np.broadcast_to(np.asarray(_SKIN), rest.shape).copy()
    d = rest - rest.mean(axis=0)
    front = d[:, 2] / np.maximum(np.linalg.norm(d, axis=1), 1e-12)
    return np.where((front > 0.96)[:, None], _PUPIL, np.where((front > 0.84)[:, None], _IRIS, _SCLERA))


def _posed_meshes(dna, expressions: Mapping[str, Mapping[str, float]], lod: int) -> tuple:
    """Positions ``(E, V, 3)`` of all of ``lod``'s meshes joined, their triangles and colours."""
    from dnarig.mesh.deform import DeformableMesh
    from dnarig.mesh.meshes import lod_meshes
    from dnarig.rig.rig import Rig

    rig = Rig(dna)
    gui = np.zeros((len(expressions), len(rig.gui_names)), np.float32)
    for k, values in enumerate(expressions.values()):
        for name, v in values.items():
            gui[k, rig.gui_index(name)] = v
    out = rig.evaluate(gui=gui, raw=rig.rest_raw, lod=lod)
    positions, triangles, colors, base = [], [], [], 0
    for m in lod_meshes(dna, lod):
        mesh = DeformableMesh.from_dna(dna, m)
        pos, _ = rig.deform(out, mesh, normals=False)
        positions.append(pos)
        triangles.append(mesh.triangles + base)
        colors.append(_mesh_colors(dna.definition.mesh_names[m], mesh.positions))
        base += len(mesh.positions)
    if not positions:
        raise ValueError(f"the DNA has no meshes at LOD {lod}")
    return np.concatenate(positions, axis=1), np.concatenate(triangles), np.concatenate(colors)


def render_poses(dna, poses: Mapping[str, Mapping[str, float]], *, lod: int = 0, size: tuple = (240, 300),
                 view: Union[str, float] = "front", crop: Optional[tuple] = None) -> list:
    """Pictures ``(H, W, 3) uint8`` of ``dna`` at each pose of GUI values, all framed like the
    first; ``crop`` ``(x0, x1, y0, y1)`` in fractions of that framing picks a part of it (e.g.
    ``(0.15, 0.85, 0.0, 0.55)`` for the mouth)."""
    positions, triangles, colors = _posed_meshes(dna, poses, lod)
    screen = positions[0] @ _camera(view)[:2].T
    lo, hi = screen.min(axis=0), screen.max(axis=0)
    x0, x1, y0, y1 = crop or (0.0, 1.0, 0.0, 1.0)
    span = hi - lo
    bounds = (lo[0] + x0 * span[0], lo[0] + x1 * span[0], lo[1] + y0 * span[1], lo[1] + y1 * span[1])
    if crop is not None:  # draw only the triangles near the cropped part (10 % margin)
        margin = 0.1 * span
        corner = screen[triangles]  # (T, 3, 2)
        near = ((corner[..., 0].max(1) >= bounds[0] - margin[0]) & (corner[..., 0].min(1) <= bounds[1] + margin[0])
                & (corner[..., 1].max(1) >= bounds[2] - margin[1]) & (corner[..., 1].min(1) <= bounds[3] + margin[1]))
        triangles = triangles[near]
        colors = colors if len(colors) == len(positions[0]) else colors[near]
    return [render_mesh(p, triangles, size=size, view=view, colors=colors, bounds=bounds) for p in positions]


def contact_sheet(dna, expressions: Mapping[str, Mapping[str, float]], path: Union[str, os.PathLike], *,
                  lod: int = 0, columns: int = 4, size: tuple = (240, 300), view: Union[str, float] = "front") -> Path:
    """Render ``dna`` (with geometry) at each named expression of GUI values into a labelled
    grid, written atomically as a PNG at ``path``; every cell uses the first expression's
    framing so the differences show. Returns the path."""
    if dna.geometry is None or not dna.geometry.meshes:
        raise ValueError("contact_sheet needs a DNA with geometry")
    if not expressions:
        raise ValueError("no expressions to render")
    positions, triangles, colors = _posed_meshes(dna, expressions, lod)
    screen = positions[0] @ _camera(view)[:2].T
    lo, hi = screen.min(axis=0), screen.max(axis=0)
    bounds = (lo[0], hi[0], lo[1], hi[1])
    cells = [render_mesh(p, triangles, size=size, view=view, colors=colors, bounds=bounds) for p in positions]
    cols = max(1, min(int(columns), len(cells)))
    rows = -(-len(cells) // cols)
    label = 26
    fig = _figure(cols * size[0], rows * (size[1] + label))
    fig.patch.set_facecolor("white")
    cell_h = 1.0 / rows
    for k, (name, image) in enumerate(zip(expressions, cells)):
        r, c = divmod(k, cols)
        ax = fig.add_axes((c / cols, 1.0 - (r + 1) * cell_h, 1.0 / cols, cell_h * size[1] / (size[1] + label)))
        ax.imshow(image, interpolation="nearest")
        ax.axis("off")
        fig.text((c + 0.5) / cols, 1.0 - r * cell_h - 0.5 * label / (rows * (size[1] + label)), name,
                 ha="center", va="center", fontsize=11)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, facecolor="white")
    atomic_write(path, buf.getvalue())
    return Path(path)

"""Pictures (``dnarig.mesh.render``): a triangle lands where its coordinates say and is lit by
its orientation; the demo head renders as a face that changes with the expression; the
contact sheet is a PNG grid written atomically."""

from __future__ import annotations

import os

import numpy as np
import pytest

import dnarig
from dnarig.mesh.deform import DeformableMesh
from dnarig.rigs.demo_head import DEMO_EXPRESSIONS, demo_head
from dnarig.rigs.examples import two_joint_rig
from dnarig.mesh.render import contact_sheet, render_mesh
from dnarig.rig.skeleton import Skeleton

WHITE = np.array([255, 255, 255])


def _ink(image: np.ndarray) -> np.ndarray:
    """Pixels that are not the white background."""
    return np.any(image != WHITE, axis=-1)


def test_a_triangle_lands_where_it_is_and_faces_decide_its_shade() -> None:
    # a triangle on the +x side only, seen from the front: it shows in the right half
    tri = np.array([[0, 1, 2]])
    front = np.array([[0.5, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0]])  # counter-clockwise seen from +z
    bounds = (-1.0, 1.0, -1.0, 1.0)
    image = render_mesh(front, tri, size=(100, 100), bounds=bounds)
    assert image.shape == (100, 100, 3) and image.dtype == np.uint8
    ink = _ink(image)
    assert ink[:, 55:].any() and not ink[:, :45].any()
    # flipping the winding turns it away from the camera: drawn, but dark
    back = render_mesh(front, tri[:, ::-1], size=(100, 100), bounds=bounds)
    lit_row = image[50, 85].astype(int)
    dark_row = back[50, 85].astype(int)
    assert dark_row.sum() < lit_row.sum() - 150
    # from the left side (camera on +x) the same triangle is edge-on: nothing much to see
    side = render_mesh(front, tri, size=(100, 100), view="left", bounds=(-1.0, 1.0, -1.0, 1.0))
    assert _ink(side).mean() < 0.05


def _posed_head(gui: dict) -> tuple:
    dna = demo_head()
    rig, skeleton = dnarig.Rig(dna), Skeleton.from_dna(dna)
    out = rig.evaluate(gui=gui)
    head = DeformableMesh.from_dna(dna, dna.definition.mesh_names.index("head_lod0_mesh"))
    pos, _ = head.deform(out.blend_shapes, skeleton.skin_matrices(out.joints))
    return pos, head.triangles, head.positions


def test_the_head_renders_as_a_face_that_opens_its_mouth() -> None:
    neutral, tris, rest = _posed_head({})
    jaw, _, _ = _posed_head(DEMO_EXPRESSIONS["jaw open"])
    x0, x1 = rest[:, 0].min(), rest[:, 0].max()
    y0, y1 = rest[:, 1].min(), rest[:, 1].max()
    bounds = (x0, x1, y0, y1)
    a = render_mesh(neutral, tris, size=(200, 260), bounds=bounds)
    b = render_mesh(jaw, tris, size=(200, 260), bounds=bounds)
    h, w = a.shape[:2]
    face = a[h // 4:3 * h // 4, w // 3:2 * w // 3]
    assert _ink(face).mean() > 0.95  # the middle of the picture is the face, not background
    assert face.astype(float).std() > 8  # shaded, not a flat fill

    diff = np.abs(a.astype(int) - b.astype(int)).sum(axis=-1) > 30
    assert diff.mean() > 0.01
    rows = np.nonzero(diff)[0]
    ink_rows = np.nonzero(_ink(a))[0]
    assert np.median(rows) > np.median(ink_rows)  # the change is in the lower face
    assert not diff[:h // 3].any()  # the top of the head stays as it was


def test_render_mesh_writes_a_png(tmp_path) -> None:
    pos, tris, _ = _posed_head({})
    path = tmp_path / "head.png"
    image = render_mesh(pos, tris, path, size=(120, 150))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image
    np.testing.assert_array_equal((matplotlib.image.imread(path)[..., :3] * 255).round().astype(np.uint8), image)


def test_contact_sheet_is_a_labelled_grid_png(tmp_path) -> None:
    path = tmp_path / "sheet.png"
    expressions = {k: DEMO_EXPRESSIONS[k] for k in ("neutral", "smile", "jaw open", "blink", "look left")}
    result = contact_sheet(demo_head(), expressions, path, lod=1, columns=3, size=(100, 120))
    assert result == path and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert os.listdir(tmp_path) == ["sheet.png"]  # no temporary file left behind
    import matplotlib.image
    sheet = matplotlib.image.imread(path)
    assert sheet.shape[1] == 300 and sheet.shape[0] > 240  # 3 columns x 2 rows of cells, plus labels
    cells = [sheet[:sheet.shape[0] // 2, c * 100:(c + 1) * 100, :3] for c in range(3)]
    assert all((cell < 0.98).any() for cell in cells)
    assert np.abs(cells[0] - cells[2]).max() > 0.2  # neutral and jaw open differ


def test_contact_sheet_needs_geometry(tmp_path) -> None:
    with pytest.raises(ValueError, match="geometry"):
        contact_sheet(two_joint_rig(), {"neutral": {}}, tmp_path / "x.png")
    assert not os.listdir(tmp_path)

"""The bundled demo head: a small, complete rig that looks and moves like a face.

Real MetaHuman DNA files cannot be shipped, so :func:`demo_head` builds a stand-in in code
(deterministic, no randomness): a stylised head surface with eye openings, eyelids, nose,
lips with a mouth opening and a chin, two eyeballs, a 17-joint facial skeleton, MetaHuman
named GUI and raw controls, joint groups, blend shapes with PSD correctives and wrinkle
animated maps, over three LODs.

Axes and units are MetaHuman's: centimetres, degrees, +x the character's left, +y up, +z
the direction the face looks (``coordinateSystem = right, up, front``).

The head is a lat-long grid around the skull centre, denser at the face. Eyes and mouth are
*slits*: along one grid row the vertices between two corner columns are duplicated, so the
rows above (upper lid, upper lip) and below (lower lid, lower lip) part. An opening profile
slides the grid parameters apart (eyes open at rest, lips just parted); the blink target is
the same surface with the profile closed. Lower LODs are the same surface on coarser grids.

>>> import dnarig
>>> from dnarig.rigs.demo_head import demo_head, DEMO_EXPRESSIONS
>>> dna = demo_head()
>>> rig = dnarig.Rig(dna); out = rig.evaluate(gui=DEMO_EXPRESSIONS["smile"])
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

from dnarig.dna.codecs import Ragged
from dnarig.mesh.deform import fan_triangles, vertex_normals
from dnarig.dna.model import (DNA, LATEST, Behavior, BlendShapeTarget, ConditionalTable, Definition, Descriptor, Geometry,
                    JointBehaviorMetadata, JointGroup, LODMapping, MachineLearnedBehavior, Mesh, RBFBehavior,
                    SkinWeights, TwistSwingBehavior)

__all__ = ["demo_head", "DEMO_EXPRESSIONS", "GUI_RANGES", "LOD_COUNT"]

F32, U16, U32 = np.float32, np.uint16, np.uint32
LOD_COUNT = 3

# ==================================================================================== controls

# (GUI control, lowest, highest value, raw control of the positive side, of the negative side);
# "{S}" expands to L and R. Raw names get MetaHuman's ``CTRL_expressions.`` prefix.
_GUI_SPEC = (
    ("CTRL_C_jaw.ty", 0.0, 1.0, "jawOpen", ""),
    ("CTRL_C_jaw.tx", -1.0, 1.0, "jawLeft", "jawRight"),
    ("CTRL_{S}_eye_blink.ty", 0.0, 1.0, "eyeBlink{S}", ""),
    ("CTRL_{S}_eye.tx", -1.0, 1.0, "eyeLookLeft{S}", "eyeLookRight{S}"),
    ("CTRL_{S}_eye.ty", -1.0, 1.0, "eyeLookUp{S}", "eyeLookDown{S}"),
    ("CTRL_{S}_brow_raiseIn.ty", 0.0, 1.0, "browRaiseIn{S}", ""),
    ("CTRL_{S}_brow_down.ty", 0.0, 1.0, "browDown{S}", ""),
    ("CTRL_{S}_mouth_cornerPull.ty", 0.0, 1.0, "mouthCornerPull{S}", ""),
    ("CTRL_{S}_mouth_cornerDepress.ty", 0.0, 1.0, "mouthCornerDepress{S}", ""),
    ("CTRL_{S}_mouth_purseU.ty", 0.0, 1.0, "mouthLipsPurseU{S}", ""),
    ("CTRL_{S}_mouth_purseD.ty", 0.0, 1.0, "mouthLipsPurseD{S}", ""),
)


def _expand(spec: tuple) -> list:
    """The GUI spec with every ``{S}`` entry doubled into its L and R controls."""
    out = []
    for entry in spec:
        sides = "LR" if "{S}" in entry[0] else "C"
        out += [tuple(x.replace("{S}", s) if isinstance(x, str) else x for x in entry) for s in sides]
    return out


_GUI = _expand(_GUI_SPEC)
#: every GUI control's declared range (the GUI -> raw table covers exactly this interval)
GUI_RANGES: dict = {g: (lo, hi) for g, lo, hi, _, _ in _GUI}
_RAW = [r for *_, pos, neg in _GUI for r in (pos, neg) if r]
_RAW_INDEX = {r: i for i, r in enumerate(_RAW)}
#: PSD correctives: pairs of raw controls whose product drives a corrective channel
_PSD_PAIRS = (("jawOpen", "mouthCornerPullL"), ("jawOpen", "mouthCornerPullR"),
              ("eyeBlinkL", "browRaiseInL"), ("eyeBlinkR", "browRaiseInR"))


def _gui_to_raw() -> ConditionalTable:
    """One linear row per driven side: ``raw = |gui|`` over that side of the range."""
    rows = []
    for g, (name, lo, hi, pos, neg) in enumerate(_GUI):
        rows.append((g, _RAW_INDEX[pos], 0.0, hi, 1.0, 0.0))
        if neg:
            rows.append((g, _RAW_INDEX[neg], lo, 0.0, -1.0, 0.0))
    a = np.asarray(rows, np.float64)
    return ConditionalTable(a[:, 0].astype(U16), a[:, 1].astype(U16), *(a[:, k].astype(F32) for k in range(2, 6)))


def _control(name: str) -> int:
    """Input-vector index of a raw control or of a PSD (``"a*b"``)."""
    if "*" in name:
        return len(_RAW) + _PSD_PAIRS.index(tuple(name.split("*")))
    return _RAW_INDEX[name]


#: named expressions as GUI values, for the CLI demo and the contact sheet
DEMO_EXPRESSIONS: dict = {
    "neutral": {},
    "smile": {"CTRL_L_mouth_cornerPull.ty": 1.0, "CTRL_R_mouth_cornerPull.ty": 1.0},
    "jaw open": {"CTRL_C_jaw.ty": 1.0},
    "blink": {"CTRL_L_eye_blink.ty": 1.0, "CTRL_R_eye_blink.ty": 1.0},
    "brow raise": {"CTRL_L_brow_raiseIn.ty": 1.0, "CTRL_R_brow_raiseIn.ty": 1.0},
    "pucker": {f"CTRL_{s}_mouth_purse{u}.ty": 1.0 for s in "LR" for u in "UD"},
    "look left": {"CTRL_L_eye.tx": 1.0, "CTRL_R_eye.tx": 1.0},
    "surprise": {"CTRL_L_brow_raiseIn.ty": 1.0, "CTRL_R_brow_raiseIn.ty": 1.0, "CTRL_C_jaw.ty": 0.6},
}

# ==================================================================================== the surface

_CENTER = np.array([0.0, 16.0, 0.0])  # skull centre; the root joint (neck base) is the origin
_RADII = np.array([7.7, 9.8, 9.3])
_EYE_AZ, _EYE_HALF, _EYE_EL = 20.0, 10.0, 8.0  # eye opening: centre azimuth, half width, row (deg)
_MOUTH_HALF, _MOUTH_EL = 16.0, -24.0  # mouth: corner azimuth, row
_EYE_RADIUS = 1.3
# grid resolution (azimuth columns, elevation rows) per LOD
_GRIDS = ((104, 66), (64, 42), (40, 28))
_EYE_GRIDS = ((24, 14), (16, 10), (12, 8))


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((np.asarray(x, np.float64) - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _bell(x: np.ndarray) -> np.ndarray:
    """A compact bump: ``(1 - x^2)^2`` inside ``|x| < 1``, 0 outside (sparse deltas)."""
    return np.clip(1.0 - np.square(x), 0.0, None) ** 2


def _gauss(*scaled: np.ndarray) -> np.ndarray:
    return np.exp(-sum(np.square(s) for s in scaled))


def _axis(knots: tuple, count: int, focus: float, width: float, gain: float) -> np.ndarray:
    """``count + 1`` increasing samples from ``knots[0]`` to ``knots[-1]`` that hit every
    knot exactly (feature rows and corner columns), ``1 + gain`` times denser near ``focus``."""
    t = np.linspace(knots[0], knots[-1], 4097)
    density = 1.0 + gain * np.exp(-((t - focus) / width) ** 2)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(t))])
    mass = np.interp(knots, t, cum)
    per = np.maximum(1, np.rint(np.diff(mass) / mass[-1] * count)).astype(int)
    per[np.argmax(per)] += count - per.sum()
    pieces = [np.interp(np.linspace(mass[k], mass[k + 1], per[k] + 1), cum, t)[:-1] for k in range(len(per))]
    out = np.concatenate(pieces + [[knots[-1]]])
    out[np.concatenate([[0], np.cumsum(per)])] = knots
    return out


def _direction(az: np.ndarray, el: np.ndarray) -> np.ndarray:
    """Unit vectors from azimuth (0 = +z front, +90 = +x) and elevation, degrees."""
    a, e = np.radians(az), np.radians(el)
    return np.stack([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)], axis=-1)


def _head_radius(az: np.ndarray, el: np.ndarray) -> np.ndarray:
    """Distance (cm) from the skull centre to the head surface (neck included) along
    ``(az, el)``: an ellipsoid with sockets, brow, nose, cheeks, muzzle, chin and ears."""
    d = _direction(az, el)
    base = 1.0 / np.sqrt(np.sum(np.square(d / _RADII), axis=-1))
    x = np.abs(az)
    r = base + (-1.0 * _gauss((x - _EYE_AZ) / 9.0, (el - _EYE_EL) / 6.5)  # eye sockets
                + 0.55 * _gauss((el - 17.5) / 4.5) * _smoothstep(40, 25, x)  # brow ridge
                + 0.9 * _gauss(az / 3.5) * _smoothstep(14, 4, el) * _smoothstep(-14, -6, el)  # nose bridge
                + 2.3 * _gauss(az / 5.0, (el + 9.0) / 5.0)  # nose tip
                + 0.7 * _gauss((x - 6.5) / 3.5, (el + 12.5) / 3.0)  # nostril wings
                + 0.6 * _gauss((x - 36.0) / 12.0, (el + 3.0) / 8.0)  # cheekbones
                + 0.7 * _gauss(az / 24.0, (el + 22.0) / 11.0)  # muzzle
                + 0.8 * _gauss(az / 8.0, (el + 43.0) / 6.0)  # chin
                - 0.35 * _gauss((x - 60.0) / 10.0, (el - 14.0) / 10.0)  # temples
                + 1.5 * _gauss((x - 92.0) / 6.0, (el - 2.0) / 9.0))  # ears
    # narrower towards the jaw line
    r = r * (1.0 - 0.12 * _smoothstep(-5, -45, el) * np.square(np.sin(np.radians(az))))
    # the neck: a cylinder of radius 5.2 down to 15 cm below the centre (none above the centre)
    cos, down = np.maximum(np.cos(np.radians(el)), 1e-6), -np.sin(np.radians(el))
    neck = np.where(down > 0, np.minimum(5.2 / cos, 15.0 / np.maximum(down, 1e-6)), 0.0)
    k = 0.8  # smooth union of head and neck
    return 0.5 * (r + neck + np.sqrt(np.square(r - neck) + k * k))


def _surface(az: np.ndarray, el: np.ndarray, lift: np.ndarray) -> np.ndarray:
    """Head surface points for grid parameters, ``lift`` cm further out along the ray."""
    return _CENTER + _direction(az, el) * (_head_radius(az, el) + lift)[..., None]


@dataclass(frozen=True)
class _Slit:
    """An opening along grid elevation ``el`` between corner azimuths ``az0 < az1``;
    ``upper``/``lower`` are the rest profiles' heights (deg) at its middle, ``reach_up`` and
    ``reach_down`` how far (deg) the parting spreads into the rows above and below."""

    el: float
    az0: float
    az1: float
    upper: float
    lower: float
    reach_up: float
    reach_down: float

    def profile(self, az: np.ndarray) -> np.ndarray:
        s = (np.asarray(az) - 0.5 * (self.az0 + self.az1)) / (0.5 * (self.az1 - self.az0))
        return np.clip(1.0 - s * s, 0.0, None)

    def shift(self, az: np.ndarray, el: np.ndarray, side: np.ndarray, closed: float = 0.0) -> np.ndarray:
        """Elevation offsets that open the slit; ``closed`` in [0, 1] brings both rims to the
        closing line (a blink)."""
        p = self.profile(az)
        line = -0.6 * self.lower  # where the rims meet when closed
        up = (1 - closed) * self.upper + closed * line
        down = (1 - closed) * -self.lower + closed * line
        dist = np.abs(el - self.el)
        return np.where(side > 0, up * _bell(dist / self.reach_up), down * _bell(dist / self.reach_down)) * p


_SLITS = (_Slit(_EYE_EL, _EYE_AZ - _EYE_HALF, _EYE_AZ + _EYE_HALF, 4.4, 2.8, 11.0, 8.0),
          _Slit(_EYE_EL, -_EYE_AZ - _EYE_HALF, -_EYE_AZ + _EYE_HALF, 4.4, 2.8, 11.0, 8.0),
          _Slit(_MOUTH_EL, -_MOUTH_HALF, _MOUTH_HALF, 0.35, 0.35, 4.0, 4.0))
_EYE_L, _EYE_R, _MOUTH = range(3)


@dataclass
class _Grid:
    """A closed lat-long grid mesh with slits: per-vertex rest parameters, per-slit sides
    (+1 above or on the upper rim, -1 below or on the lower rim), polygons as (position, uv)
    corner pairs and UVs."""

    az: np.ndarray
    el: np.ndarray
    sides: np.ndarray  # (slits, V)
    polys: list
    uvs: np.ndarray


def _grid(az_cols: np.ndarray, el_rows: np.ndarray, slits: tuple) -> _Grid:
    """The grid over azimuth columns (increasing, wrapping) and interior elevation rows
    (decreasing), poles added; each slit's rows and corner columns must be grid values."""
    n, m = len(az_cols), len(el_rows)
    vid = lambda r, c: 1 + r * n + np.asarray(c) % n  # noqa: E731
    uid = lambda r, c: r * (n + 1) + np.asarray(c)  # noqa: E731
    south = 1 + m * n
    az = np.concatenate([[0.0], np.tile(az_cols, m), [0.0]])
    el = np.concatenate([[90.0], np.repeat(el_rows, n), [-90.0]])
    row = np.concatenate([[-1], np.repeat(np.arange(m), n), [m]])
    rr, cc = np.meshgrid(np.arange(m - 1), np.arange(n), indexing="ij")
    quads = np.stack([vid(rr, cc), vid(rr + 1, cc), vid(rr + 1, cc + 1), vid(rr, cc + 1)], -1).reshape(-1, 4)
    quad_uv = np.stack([uid(rr, cc), uid(rr + 1, cc), uid(rr + 1, cc + 1), uid(rr, cc + 1)], -1).reshape(-1, 4)
    quad_row = rr.reshape(-1)
    dup_of, dup_slit = [], []
    for k, s in enumerate(slits):
        r = int(np.flatnonzero(np.isclose(el_rows, s.el))[0])
        inner = np.flatnonzero((az_cols > s.az0 + 1e-9) & (az_cols < s.az1 - 1e-9))
        new = len(az) + len(dup_of) + np.arange(len(inner))
        remap = dict(zip(vid(r, inner).tolist(), new.tolist()))
        below = quad_row == r
        quads[below] = np.vectorize(lambda v: remap.get(v, v))(quads[below])
        dup_of += vid(r, inner).tolist()
        dup_slit += [k] * len(inner)
    dup_of, dup_slit = np.asarray(dup_of, np.int64), np.asarray(dup_slit, np.int64)
    sides = np.empty((len(slits), len(az) + len(dup_of)), np.int8)
    for k, s in enumerate(slits):
        r = int(np.flatnonzero(np.isclose(el_rows, s.el))[0])
        sides[k, :len(az)] = np.where(row <= r, 1, -1)
        sides[k, len(az):] = np.where(dup_slit == k, -1, sides[k, dup_of])
    j = np.arange(n)
    tris_top = np.stack([np.zeros(n, int), vid(0, j), vid(0, j + 1)], 1)
    tris_bottom = np.stack([vid(m - 1, j), np.full(n, south), vid(m - 1, j + 1)], 1)
    pole_uv = m * (n + 1)
    uv_top = np.stack([pole_uv + j, uid(0, j), uid(0, j + 1)], 1)
    uv_bottom = np.stack([uid(m - 1, j), pole_uv + n + j, uid(m - 1, j + 1)], 1)
    u = np.arange(n + 1) / n
    v = 1.0 - (np.arange(m) + 1) / (m + 1)
    uvs = np.concatenate([np.stack(np.meshgrid(u, v), -1).reshape(-1, 2),
                          np.stack([(j + 0.5) / n, np.ones(n)], 1), np.stack([(j + 0.5) / n, np.zeros(n)], 1)])
    polys = [np.stack([np.concatenate([tris_top, tris_bottom]), np.concatenate([uv_top, uv_bottom])], -1),
             np.stack([quads, quad_uv], -1)]
    return _Grid(np.concatenate([az, az[dup_of]]), np.concatenate([el, el[dup_of]]), sides, polys, uvs)


def _head_grid(lod: int) -> _Grid:
    n, m = _GRIDS[lod]
    half = _axis((0.0, _EYE_AZ - _EYE_HALF, _MOUTH_HALF, _EYE_AZ + _EYE_HALF, 180.0), n // 2, 0.0, 40.0, 3.0)
    cols = np.concatenate([-half[:0:-1], half[:-1]])
    rows = _axis((-90.0, _MOUTH_EL, _EYE_EL, 90.0), m + 1, -6.0, 32.0, 3.0)[::-1][1:-1]
    return _grid(cols, rows, _SLITS)


class _Head:
    """One LOD's head mesh: rest positions and the shape functions its targets are made of."""

    def __init__(self, lod: int) -> None:
        g = self.grid = _head_grid(lod)
        self.lift = self._lift(g.az, g.el, g.sides)
        self.positions = self.pose()
        self.x = self.positions[:, 0]

    @staticmethod
    def _lift(az: np.ndarray, el: np.ndarray, sides: np.ndarray) -> np.ndarray:
        """Features carried by the vertices (they move with the lids and lips): lid rims
        and lips standing out, the lip line tucked in."""
        lift = np.zeros(len(az))
        for k in (_EYE_L, _EYE_R):
            s = _SLITS[k]
            rim = s.profile(az) ** 0.3 * _gauss((el - s.el) / 2.2)
            lift += 0.18 * rim
        m = _SLITS[_MOUTH]
        span = _gauss((az / 15.0) ** 2)
        upper, lower = sides[_MOUTH] > 0, sides[_MOUTH] < 0
        lift += span * (0.45 * upper * _gauss((el - m.el - 2.2) / 2.0) + 0.55 * lower * _gauss((el - m.el + 2.8) / 2.6))
        lift -= 0.2 * span * _gauss((el - m.el) / 0.9)
        return lift

    def pose(self, blink_left: float = 0.0, blink_right: float = 0.0) -> np.ndarray:
        """Positions with the slits at rest (eyes open) or blinking."""
        g = self.grid
        el = g.el.copy()
        for k, closed in ((_EYE_L, blink_left), (_EYE_R, blink_right), (_MOUTH, 0.0)):
            el = el + _SLITS[k].shift(g.az, g.el, g.sides[k], closed)
        return _surface(g.az, el, self.lift)

    def point(self, az: float, el: float) -> np.ndarray:
        """A rest surface point (no carried features) at grid parameters."""
        return _surface(np.array(az), np.array(el), np.array(0.0))

    def bump(self, center: np.ndarray, radius: tuple) -> np.ndarray:
        """Compact ellipsoidal falloff (1 at ``center``) over the rest positions."""
        d = (self.positions - center) / np.asarray(radius)
        return _bell(np.linalg.norm(d, axis=1))

    def side(self, sign: float) -> np.ndarray:
        """Smooth 0..1 selector of the character's left (sign +1) or right (-1) half."""
        return _smoothstep(-0.4, 0.4, sign * self.x)


def _mirror(p: np.ndarray, sign: float) -> np.ndarray:
    return p * np.array([sign, 1.0, 1.0])


# ---------------------------------------------------------------------------------- landmarks

def _eye_center(sign: float) -> np.ndarray:
    """Eyeball centre: just behind the closed-lid surface at the middle of the opening."""
    front = _surface(np.array(sign * _EYE_AZ), np.array(_EYE_EL - 0.5), np.array(0.0))
    normal = _direction(np.array(sign * _EYE_AZ), np.array(_EYE_EL)) + np.array([0.0, 0.0, 1.0])
    return front - normal / np.linalg.norm(normal) * (_EYE_RADIUS + 0.12)


def _landmarks() -> dict:
    """World positions of the joints (they sit at the features they move)."""
    lm = {}
    for s, sign in (("L", 1.0), ("R", -1.0)):
        lm[f"eye_{s}"] = _eye_center(sign)
        lm[f"brow_{s}"] = _surface(np.array(sign * 11.0), np.array(17.0), np.array(0.0))
        lm[f"corner_{s}"] = _surface(np.array(sign * _MOUTH_HALF), np.array(_MOUTH_EL), np.array(0.0))
    lm["lip_upper"] = _surface(np.array(0.0), np.array(_MOUTH_EL + 2.0), np.array(0.45))
    lm["lip_lower"] = _surface(np.array(0.0), np.array(_MOUTH_EL - 2.8), np.array(0.55))
    return lm


# ==================================================================================== skeleton

@dataclass(frozen=True)
class _Joint:
    name: str
    parent: str
    lowest_lod: int  # the joint is in LODs 0..lowest_lod
    where: str  # landmark name, or "x,y,z"


_JOINTS = (
    _Joint("root", "", 2, "0,0,0"),
    _Joint("neck_01", "root", 2, "0,4,-1.5"),
    _Joint("head", "neck_01", 2, "0,11,-1.5"),
    _Joint("FACIAL_C_FacialRoot", "head", 2, "0,16,0"),
    _Joint("FACIAL_C_Jaw", "FACIAL_C_FacialRoot", 2, "0,13.6,-1.2"),
    _Joint("FACIAL_L_Eye", "FACIAL_C_FacialRoot", 2, "eye_L"),
    _Joint("FACIAL_R_Eye", "FACIAL_C_FacialRoot", 2, "eye_R"),
    _Joint("FACIAL_L_LipCorner", "FACIAL_C_FacialRoot", 2, "corner_L"),
    _Joint("FACIAL_R_LipCorner", "FACIAL_C_FacialRoot", 2, "corner_R"),
    _Joint("FACIAL_L_EyelidUpperA", "FACIAL_C_FacialRoot", 1, "eye_L"),
    _Joint("FACIAL_L_EyelidLowerA", "FACIAL_C_FacialRoot", 1, "eye_L"),
    _Joint("FACIAL_R_EyelidUpperA", "FACIAL_C_FacialRoot", 1, "eye_R"),
    _Joint("FACIAL_R_EyelidLowerA", "FACIAL_C_FacialRoot", 1, "eye_R"),
    _Joint("FACIAL_L_BrowInner", "FACIAL_C_FacialRoot", 1, "brow_L"),
    _Joint("FACIAL_R_BrowInner", "FACIAL_C_FacialRoot", 1, "brow_R"),
    _Joint("FACIAL_C_LipUpper", "FACIAL_C_FacialRoot", 0, "lip_upper"),
    _Joint("FACIAL_C_LipLower", "FACIAL_C_Jaw", 0, "lip_lower"),
)
_JOINT_INDEX = {j.name: i for i, j in enumerate(_JOINTS)}


def _joint_world() -> np.ndarray:
    lm = _landmarks()
    return np.array([lm[j.where] if j.where in lm else [float(v) for v in j.where.split(",")] for j in _JOINTS])


def _lod_joints(lod: int) -> np.ndarray:
    return np.array([i for i, j in enumerate(_JOINTS) if j.lowest_lod >= lod], np.int64)


def _parents() -> np.ndarray:
    return np.array([_JOINT_INDEX.get(j.parent, 0) for j in _JOINTS], np.int64)


# ---------------------------------------------------------------------------------- skin weights

def _head_weights(h: _Head, world: np.ndarray) -> np.ndarray:
    """``(V, J)`` influence of every joint on the head (before LOD folding and pruning)."""
    g, p = h.grid, h.positions
    V = len(p)
    w = np.zeros((V, len(_JOINTS)))
    J = _JOINT_INDEX
    mouth = _SLITS[_MOUTH]
    x = np.abs(g.az)
    lower = g.sides[_MOUTH] < 0
    low = _smoothstep(mouth.el + 4.0, mouth.el - 10.0, g.el)
    span = _smoothstep(_MOUTH_HALF + 10.0, _MOUTH_HALF - 2.0, x)
    jaw = np.where(lower, np.maximum(low, span), low * (1.0 - span))
    w[:, J["FACIAL_C_Jaw"]] = jaw * _smoothstep(72, 48, x) * _smoothstep(-70, -50, g.el)
    lip = _gauss((g.az / 11.0) ** 2)
    w[:, J["FACIAL_C_LipUpper"]] = 0.6 * lip * ~lower * _gauss((g.el - mouth.el - 2.0) / 3.0)
    w[:, J["FACIAL_C_LipLower"]] = 0.6 * lip * lower * _gauss((g.el - mouth.el + 2.5) / 3.5)
    for s, sign, k in (("L", 1.0, _EYE_L), ("R", -1.0, _EYE_R)):
        corner = np.linalg.norm(p - world[J[f"FACIAL_{s}_LipCorner"]], axis=1)
        w[:, J[f"FACIAL_{s}_LipCorner"]] = 0.9 * _gauss(corner / 1.6)
        brow = np.linalg.norm(p - world[J[f"FACIAL_{s}_BrowInner"]], axis=1)
        w[:, J[f"FACIAL_{s}_BrowInner"]] = 0.8 * _gauss(brow / 2.2) * h.side(sign)
        near = _smoothstep(_EYE_HALF, 0.5 * _EYE_HALF, np.abs(g.az - sign * _EYE_AZ))
        lid = near * _bell((g.el - _EYE_EL) / 6.0)
        w[:, J[f"FACIAL_{s}_EyelidUpperA"]] = 0.9 * lid * (g.sides[k] > 0)
        w[:, J[f"FACIAL_{s}_EyelidLowerA"]] = 0.9 * lid * (g.sides[k] < 0)
    w /= np.maximum(1.0, w.sum(axis=1, keepdims=True))
    rest = 1.0 - w.sum(axis=1)
    neck = _smoothstep(-60, -80, g.el)
    w[:, J["neck_01"]] = rest * neck
    w[:, J["head"]] = rest * (1 - neck)
    return w


def _skin(w: np.ndarray, lod: int, max_influences: int) -> SkinWeights:
    """Fold the weights of joints missing from ``lod`` into their nearest present ancestor,
    keep the ``max_influences`` largest (at least 1%), normalise."""
    present = set(_lod_joints(lod).tolist())
    parents = _parents()
    w = w.copy()
    for j in range(len(_JOINTS) - 1, -1, -1):
        if j not in present:
            a = parents[j]
            while a not in present:
                a = parents[a]
            w[:, a] += w[:, j]
            w[:, j] = 0.0
    order = np.argsort(-w, axis=1, kind="stable")[:, :max_influences]
    top = np.take_along_axis(w, order, axis=1)
    keep = top >= 0.01
    keep[:, 0] = True
    top = np.where(keep, top, 0.0)
    top /= top.sum(axis=1, keepdims=True)
    offsets = np.concatenate([[0], np.cumsum(keep.sum(axis=1))]).astype(np.int64)
    return SkinWeights(Ragged(top[keep].astype(F32), offsets), Ragged(order[keep].astype(U16), offsets.copy()))


# ==================================================================================== blend shapes

def _blink(h: _Head, sign: float) -> np.ndarray:
    return h.pose(*((1.0, 0.0) if sign > 0 else (0.0, 1.0))) - h.positions


def _brow_raise(h: _Head, sign: float) -> np.ndarray:
    f = h.bump(h.point(sign * 11.0, 18.0), (4.0, 2.6, 3.0)) * h.side(sign)
    return f[:, None] * np.array([sign * 0.05, 0.55, 0.08])


def _brow_down(h: _Head, sign: float) -> np.ndarray:
    f = h.bump(h.point(sign * 13.0, 16.0), (3.6, 2.4, 3.0)) * h.side(sign)
    return f[:, None] * np.array([-sign * 0.25, -0.4, 0.12])


def _corner_pull(h: _Head, sign: float) -> np.ndarray:
    """A smile: the corner up, out and back, the cheek lifting and rounding."""
    corner = h.bump(_mirror(_landmarks()["corner_L"], sign), (3.0, 2.4, 3.0))
    cheek = h.bump(h.point(sign * 30.0, -8.0), (3.4, 3.0, 3.4))
    return (corner[:, None] * np.array([sign * 0.35, 0.45, -0.3]) + cheek[:, None] * np.array([sign * 0.08, 0.3, 0.3]))


def _corner_depress(h: _Head, sign: float) -> np.ndarray:
    corner = h.bump(_mirror(_landmarks()["corner_L"], sign), (2.6, 2.6, 3.0))
    return corner[:, None] * np.array([sign * 0.05, -0.45, 0.0])


def _purse(upper: bool) -> Callable:
    """One quadrant of a pucker: the lip pushed forward, gathered towards the middle and
    rounded away from the other lip (the mouth becomes a small "o")."""
    def shape(h: _Head, sign: float) -> np.ndarray:
        g, m = h.grid, _SLITS[_MOUTH]
        mine = (g.sides[_MOUTH] > 0) == upper
        lip = _bell(g.az / (_MOUTH_HALF + 7.0)) * _bell((g.el - m.el) / 8.0) * mine * h.side(sign)
        gather = -0.55 * np.sin(np.radians(g.az)) / np.sin(np.radians(_MOUTH_HALF))
        part = (0.18 if upper else -0.18) * _bell(g.az / _MOUTH_HALF)
        return lip[:, None] * np.stack([gather, part, np.full(len(g.az), 0.8)], 1)
    return shape


def _jaw_open(h: _Head, sign: float) -> np.ndarray:
    """The jaw's corrective: lip corners drawn in, cheeks hollowing."""
    out = np.zeros_like(h.positions)
    for s in (1.0, -1.0):
        corner = h.bump(_mirror(_landmarks()["corner_L"], s), (2.4, 2.4, 2.4))
        cheek = h.bump(h.point(s * 32.0, -24.0), (3.0, 3.5, 3.0))
        out += corner[:, None] * np.array([-s * 0.3, 0.0, 0.1]) + cheek[:, None] * np.array([-s * 0.2, 0.0, -0.1])
    return out


def _smile_open(h: _Head, sign: float) -> np.ndarray:
    """jawOpen x mouthCornerPull: keep the smiling corner up while the jaw pulls it down."""
    corner = h.bump(_mirror(_landmarks()["corner_L"], sign), (2.4, 2.4, 2.4))
    return corner[:, None] * np.array([sign * 0.15, 0.4, -0.1])


def _blink_brow(h: _Head, sign: float) -> np.ndarray:
    """eyeBlink x browRaiseIn: a closing lid drags the raised brow down a little."""
    f = h.bump(h.point(sign * 14.0, 15.0), (3.5, 2.5, 3.0)) * h.side(sign)
    return f[:, None] * np.array([0.0, -0.25, 0.0])


# (channel name, driver: raw control or "a*b" PSD, lowest LOD, shape, side sign)
_CHANNELS = (
    ("jawOpen", "jawOpen", 2, _jaw_open, 1.0),
    ("eyeBlinkL", "eyeBlinkL", 2, _blink, 1.0),
    ("eyeBlinkR", "eyeBlinkR", 2, _blink, -1.0),
    ("mouthCornerPullL", "mouthCornerPullL", 2, _corner_pull, 1.0),
    ("mouthCornerPullR", "mouthCornerPullR", 2, _corner_pull, -1.0),
    ("browRaiseInL", "browRaiseInL", 1, _brow_raise, 1.0),
    ("browRaiseInR", "browRaiseInR", 1, _brow_raise, -1.0),
    ("browDownL", "browDownL", 1, _brow_down, 1.0),
    ("browDownR", "browDownR", 1, _brow_down, -1.0),
    ("mouthCornerDepressL", "mouthCornerDepressL", 1, _corner_depress, 1.0),
    ("mouthCornerDepressR", "mouthCornerDepressR", 1, _corner_depress, -1.0),
    ("mouthLipsPurseUL", "mouthLipsPurseUL", 1, _purse(True), 1.0),
    ("mouthLipsPurseUR", "mouthLipsPurseUR", 1, _purse(True), -1.0),
    ("mouthLipsPurseDL", "mouthLipsPurseDL", 1, _purse(False), 1.0),
    ("mouthLipsPurseDR", "mouthLipsPurseDR", 1, _purse(False), -1.0),
    ("jawOpen_mouthCornerPullL", "jawOpen*mouthCornerPullL", 0, _smile_open, 1.0),
    ("jawOpen_mouthCornerPullR", "jawOpen*mouthCornerPullR", 0, _smile_open, -1.0),
    ("eyeBlinkL_browRaiseInL", "eyeBlinkL*browRaiseInL", 0, _blink_brow, 1.0),
    ("eyeBlinkR_browRaiseInR", "eyeBlinkR*browRaiseInR", 0, _blink_brow, -1.0),
)


def _targets(h: _Head, lod: int) -> list:
    """Sparse targets of the channels used at ``lod`` (deltas under 1e-4 cm dropped)."""
    out = []
    for c, (_, _, lowest, shape, sign) in enumerate(_CHANNELS):
        if lowest < lod:
            continue
        delta = shape(h, sign)
        idx = np.flatnonzero(np.abs(delta).max(axis=1) > 1e-4)
        out.append(BlendShapeTarget(np.round(delta[idx], 5).astype(F32), idx.astype(U32), c))
    return out


# ==================================================================================== behavior

def _joint_groups() -> list:
    """Jaw, eyes + lids, brows and mouth groups; rows of joints kept longest come first."""
    J = _JOINT_INDEX
    T = {"tx": 0, "ty": 1, "tz": 2, "rx": 3, "ry": 4, "rz": 5}

    def group(rows: list) -> JointGroup:
        """``rows``: (joint, attribute, {raw control: value}) in LOD order."""
        inputs = sorted({_control(c) for *_, vals in rows for c in vals})
        col = {c: k for k, c in enumerate(inputs)}
        m = np.zeros((len(rows), len(inputs)))
        for r, (_, _, vals) in enumerate(rows):
            for c, v in vals.items():
                m[r, col[_control(c)]] = v
        level = np.array([_JOINTS[J[j]].lowest_lod for j, _, _ in rows])
        joints = sorted({J[j] for j, _, _ in rows})
        return JointGroup(lods=np.array([(level >= l).sum() for l in range(LOD_COUNT)], U16),
                          input_indices=np.asarray(inputs, U16),
                          output_indices=np.array([J[j] * 9 + T[a] for j, a, _ in rows], U16),
                          values=m.astype(F32).reshape(-1), joint_indices=np.asarray(joints, U16))

    jaw = group([("FACIAL_C_Jaw", "tx", {"jawLeft": 0.35, "jawRight": -0.35}),
                 ("FACIAL_C_Jaw", "tz", {"jawOpen": 0.25}),
                 ("FACIAL_C_Jaw", "rx", {"jawOpen": 16.0}),
                 ("FACIAL_C_Jaw", "ry", {"jawLeft": 5.0, "jawRight": -5.0})])
    eyes, lids, brows, corners = [], [], [], []
    for s, sign in (("L", 1.0), ("R", -1.0)):
        look = {f"eyeLookUp{s}": -18.0, f"eyeLookDown{s}": 18.0}
        eyes += [(f"FACIAL_{s}_Eye", "rx", look),
                 (f"FACIAL_{s}_Eye", "ry", {f"eyeLookLeft{s}": 20.0, f"eyeLookRight{s}": -20.0})]
        lids += [(f"FACIAL_{s}_EyelidUpperA", "rx", {f"eyeLookUp{s}": -10.0, f"eyeLookDown{s}": 9.0}),
                 (f"FACIAL_{s}_EyelidLowerA", "rx", {f"eyeLookUp{s}": -4.0, f"eyeLookDown{s}": 6.0})]
        brows += [(f"FACIAL_{s}_BrowInner", "tx", {f"browDown{s}": -sign * 0.2}),
                  (f"FACIAL_{s}_BrowInner", "ty", {f"browRaiseIn{s}": 0.45, f"browDown{s}": -0.35})]
        purse = {f"mouthLipsPurseU{s}": 0.5, f"mouthLipsPurseD{s}": 0.5}
        corners += [(f"FACIAL_{s}_LipCorner", "tx", {f"mouthCornerPull{s}": sign * 0.3,
                                                     f"mouthCornerDepress{s}": sign * 0.05,
                                                     **{k: -sign * v * 0.5 for k, v in purse.items()}}),
                    (f"FACIAL_{s}_LipCorner", "ty", {f"mouthCornerPull{s}": 0.45, f"mouthCornerDepress{s}": -0.4}),
                    (f"FACIAL_{s}_LipCorner", "tz", {f"mouthCornerPull{s}": -0.25,
                                                     **{k: v * 0.6 for k, v in purse.items()}})]
    lips = [("FACIAL_C_LipUpper", "ty", {"mouthLipsPurseUL": -0.05, "mouthLipsPurseUR": -0.05}),
            ("FACIAL_C_LipUpper", "tz", {"mouthLipsPurseUL": 0.25, "mouthLipsPurseUR": 0.25}),
            ("FACIAL_C_LipLower", "ty", {"mouthLipsPurseDL": 0.05, "mouthLipsPurseDR": 0.05}),
            ("FACIAL_C_LipLower", "tz", {"mouthLipsPurseDL": 0.25, "mouthLipsPurseDR": 0.25})]
    return [jaw, group(eyes + lids), group(brows), group(corners + lips)]


# (animated map, driving control, input value where the map starts rising, lowest LOD)
_MAPS = (
    ("head_wm1_browsRaiseIn_L", "browRaiseInL", 0.0, 2),
    ("head_wm1_browsRaiseIn_R", "browRaiseInR", 0.0, 2),
    ("head_wm3_smile_L", "mouthCornerPullL", 0.0, 2),
    ("head_wm3_smile_R", "mouthCornerPullR", 0.0, 2),
    ("head_wm2_blink_L", "eyeBlinkL", 0.3, 1),
    ("head_wm2_blink_R", "eyeBlinkR", 0.3, 1),
    ("head_wm2_browsDown_L", "browDownL", 0.0, 1),
    ("head_wm2_browsDown_R", "browDownR", 0.0, 1),
    ("head_wm1_jawOpen", "jawOpen", 0.2, 1),
)


def _animated_maps() -> tuple:
    """One ramp row per map (0 below its start, 1 at full input); LOD 2's maps first."""
    slope = np.array([1.0 / (1.0 - start) for _, _, start, _ in _MAPS])
    table = ConditionalTable(np.array([_control(c) for _, c, _, _ in _MAPS], U16), np.arange(len(_MAPS), dtype=U16),
                             np.array([s for _, _, s, _ in _MAPS], F32), np.ones(len(_MAPS), F32),
                             slope.astype(F32), (-slope * np.array([s for _, _, s, _ in _MAPS])).astype(F32))
    level = np.array([m[3] for m in _MAPS])
    return np.array([(level >= l).sum() for l in range(LOD_COUNT)], U16), table


def _mapping(lists: list) -> LODMapping:
    return LODMapping.from_lists([np.asarray(x, U16) for x in lists])


# ==================================================================================== geometry

def _mesh(positions: np.ndarray, grid: _Grid, skin: SkinWeights, targets: list, max_influences: int) -> Mesh:
    """A DNA mesh from grid polygons: layouts are the distinct (position, uv) corners,
    normals are per position (area weighted)."""
    corners = np.concatenate([p.reshape(-1, 2) for p in grid.polys])
    key = corners[:, 0] * len(grid.uvs) + corners[:, 1]
    uniq, inverse = np.unique(key, return_inverse=True)
    sizes = np.concatenate([np.full(len(p), p.shape[1]) for p in grid.polys])
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    lay_pos = (uniq // len(grid.uvs)).astype(U32)
    tris = fan_triangles(offsets, lay_pos[inverse].astype(np.int64))
    normals = vertex_normals(positions, tris)
    return Mesh(positions=positions.astype(F32), texture_coordinates=grid.uvs.astype(F32), normals=normals,
                layout_positions=lay_pos, layout_texture_coordinates=(uniq % len(grid.uvs)).astype(U32),
                layout_normals=lay_pos.copy(), faces=Ragged(inverse.astype(U32), offsets),
                maximum_influence_per_vertex=max_influences, skin_weights=skin, blend_shape_targets=targets)


def _eye_mesh(lod: int, center: np.ndarray, joint: int) -> Mesh:
    """An eyeball: a sphere whose poles face front and back (the iris is the front cap)."""
    n, m = _EYE_GRIDS[lod]
    grid = _grid(np.arange(n) * 360.0 / n - 180.0, np.linspace(90, -90, m + 2)[1:-1], ())
    d = _direction(grid.az, grid.el)
    # the grid's +y pole turned to +z: (x, y, z) -> (x, -z, y) keeps the winding outward
    p = center + _EYE_RADIUS * np.stack([d[:, 0], -d[:, 2], d[:, 1]], 1)
    V = len(p)
    skin = SkinWeights(Ragged(np.ones(V, F32), np.arange(V + 1, dtype=np.int64)),
                       Ragged(np.full(V, joint, U16), np.arange(V + 1, dtype=np.int64)))
    return _mesh(np.round(p, 5), grid, skin, [], 1)


def _geometry() -> tuple:
    """Meshes ``head_lod{l}_mesh, eyeLeft_lod{l}_mesh, eyeRight_lod{l}_mesh`` per LOD."""
    world = _joint_world()
    meshes, names = [], []
    for lod in range(LOD_COUNT):
        h = _Head(lod)
        skin = _skin(_head_weights(h, world), lod, 4)
        meshes.append(_mesh(np.round(h.positions, 5), h.grid, skin, _targets(h, lod), 4))
        for side, s in (("Left", "L"), ("Right", "R")):
            j = _JOINT_INDEX[f"FACIAL_{s}_Eye"]
            meshes.append(_eye_mesh(lod, world[j], j))
        names += [f"head_lod{lod}_mesh", f"eyeLeft_lod{lod}_mesh", f"eyeRight_lod{lod}_mesh"]
    return Geometry(meshes), names


# ==================================================================================== the DNA

def _build() -> DNA:
    world = _joint_world()
    parents = _parents()
    local = world - world[parents]
    local[0] = world[0]
    geometry, mesh_names = _geometry()
    R, P = len(_RAW), len(_PSD_PAIRS)
    levels = np.array([c[2] for c in _CHANNELS])
    mesh_bs = [(3 * l, c) for l in range(LOD_COUNT) for c in np.flatnonzero(levels >= l)]
    definition = Definition(
        lod_joint_mapping=_mapping([_lod_joints(l) for l in range(LOD_COUNT)]),
        lod_blend_shape_mapping=_mapping([np.flatnonzero(levels >= l) for l in range(LOD_COUNT)]),
        lod_animated_map_mapping=_mapping([[k for k, m in enumerate(_MAPS) if m[3] >= l] for l in range(LOD_COUNT)]),
        lod_mesh_mapping=_mapping([[3 * l, 3 * l + 1, 3 * l + 2] for l in range(LOD_COUNT)]),
        gui_control_names=[g[0] for g in _GUI], raw_control_names=[f"CTRL_expressions.{r}" for r in _RAW],
        joint_names=[j.name for j in _JOINTS], blend_shape_channel_names=[c[0] for c in _CHANNELS],
        animated_map_names=[m[0] for m in _MAPS], mesh_names=mesh_names,
        mesh_blend_shape_mesh_indices=np.array([m for m, _ in mesh_bs], U16),
        mesh_blend_shape_channel_indices=np.array([c for _, c in mesh_bs], U16),
        joint_hierarchy=parents.astype(U16), neutral_joint_translations=np.round(local, 5).astype(F32),
        neutral_joint_rotations=np.zeros((len(_JOINTS), 3), F32))
    psd_columns = np.array([_RAW_INDEX[r] for pair in _PSD_PAIRS for r in pair], U16)
    map_lods, map_table = _animated_maps()
    behavior = Behavior(
        psd_count=P, gui_to_raw=_gui_to_raw(), psd_rows=np.repeat(np.arange(R, R + P), 2).astype(U16),
        psd_columns=psd_columns, psd_values=np.ones(2 * P, F32), joint_row_count=9 * len(_JOINTS),
        joint_column_count=R + P, joint_groups=_joint_groups(),
        blend_shape_lods=np.array([(levels >= l).sum() for l in range(LOD_COUNT)], U16),
        blend_shape_input_indices=np.array([_control(c[1]) for c in _CHANNELS], U16),
        blend_shape_output_indices=np.arange(len(_CHANNELS), dtype=U16),
        animated_map_lods=map_lods, animated_maps=map_table)
    descriptor = Descriptor(
        name="dnarig demo head", archetype=5, gender=2, age=30,
        metadata=[("generator", "dnarig.demo_head")], translation_unit=0, rotation_unit=0,
        coordinate_system=(1, 2, 4), lod_count=LOD_COUNT, db_max_lod=0, db_complexity="Base",
        db_name="dnarig_demo")
    def empty() -> LODMapping:
        return LODMapping.from_lists([[] for _ in range(LOD_COUNT)])

    return DNA(version=LATEST, descriptor=descriptor, definition=definition, behavior=behavior, geometry=geometry,
               ml=MachineLearnedBehavior(lod_neural_network_mapping=empty()),
               rbf=RBFBehavior(lod_solver_mapping=empty()),
               twist_swing=TwistSwingBehavior(),
               joint_behavior_metadata=JointBehaviorMetadata(np.zeros((len(_JOINTS), 3), U16)))


@lru_cache(maxsize=1)
def _cached() -> DNA:
    return _build()


def demo_head() -> DNA:
    """The demo head rig (a fresh copy each call, so callers may edit it)."""
    return _cached().copy()

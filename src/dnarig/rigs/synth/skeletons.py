"""Face and body skeletons: joint templates, hierarchy, neutral pose and the RBF drivers."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from dnarig.rigs.synth.common import _apportion, _direction, _unique_names
from dnarig.rigs.synth.dimensions import Dimensions


# ==================================================================================== skeletons

@dataclass
class _Skeleton:
    names: list
    parents: np.ndarray  # (J,) int64, parents before children
    world: np.ndarray  # (J, 3) float64 bind-pose positions
    importance: np.ndarray  # (J,) keys: a child's key exceeds its parent's (LODs are key prefixes)
    animated: np.ndarray  # (J,) bool: may get joint-group rows
    region: np.ndarray  # (J,) int64 region / driver label (joint-group partitions follow it)
    structural: np.ndarray  # (J,) bool: template joints (twist/swing outputs are picked here first)


# face template: (name, parent, world position cm, animated)
_FACE_TEMPLATE = (
    ("spine_04", "", (0.0, 133.0, -4.0), False),
    ("spine_05", "spine_04", (0.0, 142.0, -4.0), False),
    ("neck_01", "spine_05", (0.0, 150.0, -3.0), False),
    ("neck_02", "neck_01", (0.0, 155.0, -2.0), False),
    ("head", "neck_02", (0.0, 160.0, -1.0), False),
    ("FACIAL_C_FacialRoot", "head", (0.0, 166.0, 1.5), False),
    ("FACIAL_C_Neck1Root", "neck_01", (0.0, 151.0, 2.0), False),
    ("FACIAL_C_Neck2Root", "neck_02", (0.0, 156.0, 3.0), False),
    ("FACIAL_C_Jaw", "FACIAL_C_FacialRoot", (0.0, 161.0, 0.0), True),
    ("FACIAL_L_Eye", "FACIAL_C_FacialRoot", (3.2, 167.5, 7.0), True),
    ("FACIAL_R_Eye", "FACIAL_C_FacialRoot", (-3.2, 167.5, 7.0), True),
    ("FACIAL_C_TeethUpper", "FACIAL_C_FacialRoot", (0.0, 160.5, 7.5), True),
    ("FACIAL_C_TeethLower", "FACIAL_C_Jaw", (0.0, 159.0, 7.0), True),
    ("FACIAL_C_Tongue1", "FACIAL_C_Jaw", (0.0, 158.5, 2.0), True),
    ("FACIAL_C_Tongue2", "FACIAL_C_Tongue1", (0.0, 158.8, 3.5), True),
    ("FACIAL_C_Tongue3", "FACIAL_C_Tongue2", (0.0, 159.0, 5.0), True),
    ("FACIAL_C_Tongue4", "FACIAL_C_Tongue3", (0.0, 159.1, 6.5), True),
)
# facial regions: (name, sides, parent, azimuth, elevation, spread (degrees), weight, LOD importance)
_FACE_REGIONS = (
    ("Forehead", "LR", "FACIAL_C_FacialRoot", 14, 40, 10, 3.0, 1.0),
    ("Brow", "LR", "FACIAL_C_FacialRoot", 24, 25, 9, 4.0, 0.6),
    ("EyelidUpper", "LR", "FACIAL_C_FacialRoot", 28, 12, 5, 4.0, 0.5),
    ("EyelidLower", "LR", "FACIAL_C_FacialRoot", 28, 4, 5, 3.0, 0.6),
    ("Squint", "LR", "FACIAL_C_FacialRoot", 40, 3, 7, 2.0, 0.9),
    ("Cheek", "LR", "FACIAL_C_FacialRoot", 50, -12, 12, 4.0, 0.8),
    ("Nose", "LR", "FACIAL_C_FacialRoot", 6, 0, 6, 2.5, 0.8),
    ("Nasolabial", "LR", "FACIAL_C_FacialRoot", 22, -14, 7, 3.0, 0.9),
    ("LipUpper", "LR", "FACIAL_C_FacialRoot", 9, -20, 7, 4.0, 0.5),
    ("LipLower", "LR", "FACIAL_C_Jaw", 9, -28, 7, 4.0, 0.5),
    ("LipCorner", "LR", "FACIAL_C_FacialRoot", 23, -24, 3, 1.5, 0.5),
    ("Jaw", "LR", "FACIAL_C_Jaw", 38, -38, 12, 4.0, 0.8),
    ("Chin", "LR", "FACIAL_C_Jaw", 8, -44, 7, 2.5, 0.8),
    ("Temple", "LR", "FACIAL_C_FacialRoot", 72, 18, 9, 2.0, 1.4),
    ("Ear", "LR", "FACIAL_C_FacialRoot", 92, 5, 7, 2.0, 1.6),
    ("Neck", "LR", "FACIAL_C_Neck2Root", 30, -68, 18, 3.0, 1.3),
)


class _HeadShape:
    """A head-like closed surface: a deformed ellipsoid around the facial root, star-shaped
    from its centre (so every radial ray meets it once)."""

    center = np.array([0.0, 166.0, 1.5])
    radii = np.array([7.8, 11.2, 9.6])

    def __init__(self, rng: np.random.Generator) -> None:
        self.freq = rng.standard_normal((5, 3)) * 1.6
        self.phase = rng.uniform(0, 2 * math.pi, 5)
        self.amp = rng.uniform(0.01, 0.035, 5)

    def radial(self, d: np.ndarray) -> np.ndarray:
        f = 1.0 + (self.amp * np.sin(d @ self.freq.T + self.phase)).sum(axis=-1)
        nose = _direction(np.array(0.0), np.array(-2.0))
        f = f + 0.14 * np.exp(-np.sum((d - nose) ** 2, axis=-1) / 0.02)  # nose
        chin = _direction(np.array(0.0), np.array(-45.0))
        return f + 0.05 * np.exp(-np.sum((d - chin) ** 2, axis=-1) / 0.05)  # chin

    def point(self, d: np.ndarray, depth: float | np.ndarray = 0.0) -> np.ndarray:
        """Surface points in directions ``d`` (unit, (..., 3)), ``depth`` cm inside."""
        scale = self.radial(d) - np.asarray(depth) / 10.0
        return self.center + self.radii * d * scale[..., None]


class _BodyShape(_HeadShape):
    """A body-sized closed surface around the skeleton (a stand-in, not anatomy)."""

    center = np.array([0.0, 90.0, 0.0])
    radii = np.array([62.0, 90.0, 16.0])

    def radial(self, d: np.ndarray) -> np.ndarray:
        return 1.0 + (self.amp * np.sin(d @ self.freq.T + self.phase)).sum(axis=-1)


def _face_skeleton(dims: Dimensions, rng: np.random.Generator, shape: _HeadShape) -> _Skeleton:
    J = dims.joints
    names, parents, world, animated, region, keys = [], [], [], [], [], []
    index = {}
    for name, parent, pos, anim in _FACE_TEMPLATE[:J]:
        p = index.get(parent, 0)
        index[name] = len(names)
        names.append(name)
        parents.append(p)
        world.append(pos)
        animated.append(anim)
        region.append(-1 - len(names))
        keys.append((keys[p] if names[:-1] else 0.0) + 1e-3)
    T = len(names)
    leaves = J - T
    if leaves > 0:
        groups = [(r, s) for r in range(len(_FACE_REGIONS)) for s in _FACE_REGIONS[r][1]]
        counts = _apportion(leaves, [_FACE_REGIONS[r][6] for r, _ in groups])
        for (r, side), n in zip(groups, counts):
            reg, _, anchor, az, el, spread, _, imp = _FACE_REGIONS[r]
            if not n:
                continue
            sign = -1.0 if side == "R" else 1.0
            a = sign * (az + spread * rng.standard_normal(n))
            e = el + spread * rng.standard_normal(n)
            pts = shape.point(_direction(a, e), rng.uniform(0.2, 1.0, n))
            home = index.get(anchor, T - 1)
            first = len(names)
            for k in range(n):
                # parent: the region's anchor, or (a third of the time) an earlier joint of the region
                p = home if k == 0 or rng.random() > 0.33 else first + int(rng.integers(k))
                names.append(f"FACIAL_{side}_{reg}{k + 1}")
                parents.append(p)
                world.append(tuple(pts[k]))
                animated.append(True)
                region.append(2 * r + (side == "R"))
                keys.append(keys[p] + imp * float(rng.exponential(1.0)))
    return _Skeleton(names, np.asarray(parents, np.int64), np.asarray(world, np.float64), np.asarray(keys),
                     np.asarray(animated, bool), np.asarray(region, np.int64), np.arange(J) < T)


# body template: (name, parent, world position cm); "{s}" = side l / r (x mirrored)
_BODY_CORE = (
    ("root", "", (0.0, 0.0, 0.0)),
    ("pelvis", "root", (0.0, 95.0, 0.0)),
    ("spine_01", "pelvis", (0.0, 100.0, 0.0)),
    ("spine_02", "spine_01", (0.0, 108.0, 0.0)),
    ("spine_03", "spine_02", (0.0, 116.0, 0.0)),
    ("spine_04", "spine_03", (0.0, 124.0, 0.0)),
    ("spine_05", "spine_04", (0.0, 132.0, 0.0)),
    ("neck_01", "spine_05", (0.0, 146.0, 0.0)),
    ("neck_02", "neck_01", (0.0, 151.0, 1.0)),
    ("head", "neck_02", (0.0, 157.0, 2.0)),
)
_BODY_SIDE = (
    ("clavicle_{s}", "spine_05", (3.0, 140.0, 2.0)),
    ("upperarm_{s}", "clavicle_{s}", (17.0, 142.0, -2.0)),
    ("lowerarm_{s}", "upperarm_{s}", (45.0, 142.0, -2.0)),
    ("hand_{s}", "lowerarm_{s}", (70.0, 142.0, -2.0)),
    ("thumb_01_{s}", "hand_{s}", (72.0, 141.0, 1.0)),
    ("thumb_02_{s}", "thumb_01_{s}", (75.0, 140.0, 3.0)),
    ("thumb_03_{s}", "thumb_02_{s}", (77.0, 139.0, 4.5)),
    ("index_metacarpal_{s}", "hand_{s}", (72.0, 142.0, 0.0)),
    ("index_01_{s}", "index_metacarpal_{s}", (79.0, 142.0, 1.0)),
    ("index_02_{s}", "index_01_{s}", (83.0, 142.0, 1.0)),
    ("index_03_{s}", "index_02_{s}", (85.5, 142.0, 1.0)),
    ("middle_metacarpal_{s}", "hand_{s}", (72.0, 142.0, -1.5)),
    ("middle_01_{s}", "middle_metacarpal_{s}", (79.5, 142.0, -1.5)),
    ("middle_02_{s}", "middle_01_{s}", (84.0, 142.0, -1.5)),
    ("middle_03_{s}", "middle_02_{s}", (86.5, 142.0, -1.5)),
    ("ring_metacarpal_{s}", "hand_{s}", (72.0, 142.0, -3.0)),
    ("ring_01_{s}", "ring_metacarpal_{s}", (79.0, 142.0, -3.0)),
    ("ring_02_{s}", "ring_01_{s}", (83.0, 142.0, -3.0)),
    ("ring_03_{s}", "ring_02_{s}", (85.5, 142.0, -3.0)),
    ("pinky_metacarpal_{s}", "hand_{s}", (72.0, 142.0, -4.5)),
    ("pinky_01_{s}", "pinky_metacarpal_{s}", (77.5, 142.0, -4.5)),
    ("pinky_02_{s}", "pinky_01_{s}", (80.5, 142.0, -4.5)),
    ("pinky_03_{s}", "pinky_02_{s}", (82.5, 142.0, -4.5)),
    ("thigh_{s}", "pelvis", (9.0, 90.0, 0.0)),
    ("calf_{s}", "thigh_{s}", (9.0, 48.0, 1.0)),
    ("foot_{s}", "calf_{s}", (9.0, 8.0, -2.0)),
    ("ball_{s}", "foot_{s}", (9.0, 1.0, 12.0)),
    ("upperarm_twist_01_{s}", "upperarm_{s}", (26.0, 142.0, -2.0)),
    ("upperarm_twist_02_{s}", "upperarm_{s}", (35.0, 142.0, -2.0)),
    ("lowerarm_twist_01_{s}", "lowerarm_{s}", (53.0, 142.0, -2.0)),
    ("lowerarm_twist_02_{s}", "lowerarm_{s}", (61.0, 142.0, -2.0)),
    ("thigh_twist_01_{s}", "thigh_{s}", (9.0, 76.0, 0.3)),
    ("thigh_twist_02_{s}", "thigh_{s}", (9.0, 62.0, 0.6)),
    ("calf_twist_01_{s}", "calf_{s}", (9.0, 35.0, 0.0)),
    ("calf_twist_02_{s}", "calf_{s}", (9.0, 21.0, -1.0)),
)
# quaternion inputs in priority order (solver LODs and corrective counts follow it)
_BODY_DRIVERS = tuple(
    n for pair in (("upperarm_l", "upperarm_r"), ("thigh_l", "thigh_r"), ("clavicle_l", "clavicle_r"),
                   ("lowerarm_l", "lowerarm_r"), ("calf_l", "calf_r"), ("hand_l", "hand_r"), ("foot_l", "foot_r"),
                   ("spine_01", "spine_02", "spine_03", "spine_04", "spine_05", "neck_01", "neck_02", "head",
                    "pelvis"),
                   ("ball_l", "ball_r"), ("thumb_01_l", "thumb_01_r"), ("index_01_l", "index_01_r"),
                   ("middle_01_l", "middle_01_r"), ("ring_01_l", "ring_01_r"), ("pinky_01_l", "pinky_01_r"),
                   ("thumb_02_l", "thumb_02_r"), ("index_02_l", "index_02_r"), ("middle_02_l", "middle_02_r"),
                   ("ring_02_l", "ring_02_r"), ("pinky_02_l", "pinky_02_r"), ("thumb_03_l", "thumb_03_r"),
                   ("index_03_l", "index_03_r"), ("middle_03_l", "middle_03_r"), ("ring_03_l", "ring_03_r"),
                   ("pinky_03_l", "pinky_03_r"))
    for n in pair)
_FACE_DRIVERS = ("neck_02", "neck_01", "head", "spine_05", "spine_04") + _BODY_DRIVERS
_CORRECTIVE_DIRECTIONS = ("fwd", "bck", "in", "out", "up", "dn", "fwdIn", "fwdOut", "bckIn", "bckOut", "upIn",
                          "upOut", "dnIn", "dnOut")
# (twist/swing driver, output joint stems); "{s}" = side
_TWIST_SPECS = (("upperarm_{s}", ("upperarm_twist_01_{s}", "upperarm_twist_02_{s}")),
                ("hand_{s}", ("lowerarm_twist_01_{s}", "lowerarm_twist_02_{s}")),
                ("thigh_{s}", ("thigh_twist_01_{s}", "thigh_twist_02_{s}")),
                ("foot_{s}", ("calf_twist_01_{s}", "calf_twist_02_{s}")))
_SWING_SPECS = (("upperarm_{s}", ("upperarm_correctiveRoot_{s}",)), ("thigh_{s}", ("thigh_correctiveRoot_{s}",)),
                ("clavicle_{s}", ("clavicle_correctiveRoot_{s}",)), ("calf_{s}", ("calf_correctiveRoot_{s}",)))


def _sided(template: str) -> list:
    return [template.replace("{s}", s) for s in "lr"] if "{s}" in template else [template]


def _driver_names(dims: Dimensions) -> list:
    pool = _BODY_DRIVERS if dims.style == "body" else _FACE_DRIVERS
    names = list(pool[:dims.quaternion_inputs])
    names += [f"driver_{k:02d}" for k in range(len(names), dims.quaternion_inputs)]
    return names


def _corrective_name(bone: str, what: str) -> str:
    """``upperarm_l`` + ``out`` -> ``upperarm_out_l``; ``spine_04`` + ``out`` -> ``spine_04_out``."""
    m = re.fullmatch(r"(.*)_([lr])", bone)
    return f"{m.group(1)}_{what}_{m.group(2)}" if m else f"{bone}_{what}"


def _body_skeleton(dims: Dimensions, rng: np.random.Generator, drivers: list) -> _Skeleton:
    J = dims.joints
    template = [(n, p, pos) for n, p, pos in _BODY_CORE]
    for s, sign in (("l", 1.0), ("r", -1.0)):
        for n, p, (x, y, z) in _BODY_SIDE:
            template.append((n.replace("{s}", s), p.replace("{s}", s), (sign * x, y, z)))
    names, parents, world, keys, region = [], [], [], [], []
    index = {}
    for n, p, pos in template[:J]:
        q = index.get(p, 0)
        index[n] = len(names)
        names.append(n)
        parents.append(q)
        world.append(pos)
        keys.append((keys[q] if names[:-1] else 0.0) + (0.05 if re.search(r"_0[23]_|_03", n) else 1e-3))
        region.append(-1 - len(names))
    T = len(names)
    extra = J - T
    if extra > 0:
        bones = [(k, d) for k, d in enumerate(drivers) if d in index] or [(-1, names[min(1, T - 1)])]
        weights = 1.0 / (1.0 + 0.15 * np.arange(len(bones)))
        counts = _apportion(extra, weights)
        for (b, bone), n in zip(bones, counts):
            if not n:
                continue
            home = index[bone]
            if n >= 2:
                root = len(names)
                names.append(_corrective_name(bone, "correctiveRoot"))
                parents.append(home)
                world.append(tuple(np.asarray(world[home]) + rng.normal(0, 0.5, 3)))
                keys.append(keys[home] + 0.2 * float(rng.exponential(1.0)))
                region.append(b)
                index[names[-1]] = root
                home, n = root, n - 1
            for k in range(n):
                base = _CORRECTIVE_DIRECTIONS[k % len(_CORRECTIVE_DIRECTIONS)]
                what = base if k < len(_CORRECTIVE_DIRECTIONS) else f"{base}{k // len(_CORRECTIVE_DIRECTIONS) + 1}"
                names.append(_corrective_name(bone, what))
                parents.append(home)
                offset = rng.standard_normal(3)
                world.append(tuple(np.asarray(world[home]) + 4.0 * offset / np.linalg.norm(offset)))
                keys.append(keys[home] + float(rng.exponential(1.0)))
                region.append(b)
    names = _unique_names(names)
    structural = np.arange(len(names)) < T
    animated = ~structural & np.array(["correctiveRoot" not in n for n in names])
    return _Skeleton(names, np.asarray(parents, np.int64), np.asarray(world, np.float64), np.asarray(keys),
                     animated, np.asarray(region, np.int64), structural)

"""Seeded synthetic rigs at real MetaHuman scale (``dnarig synth``).

Real MetaHuman DNA files cannot be shipped, so this module builds stand-ins: complete,
valid rigs whose *dimensions* are those of the real ones (controls, PSDs, joints per LOD,
joint-group sizes, blend shapes, animated maps, RBF solvers, twist/swing set-ups, meshes)
while every number in them is made up.

>>> from dnarig.synth import synthesize, HeadDimensions
>>> dna = synthesize("metahuman-head", seed=1)           # ~8 MB of behavior, < 1 s
>>> dna = synthesize(HeadDimensions(joints=200, joints_per_lod=(150, 120, 90, 60, 30, 20, 12, 8),
...                                 joint_group_rows=600, joint_group_values=60_000))

Presets (:data:`PRESETS`): ``tiny`` and ``small`` exercise every layer (GUI->raw table,
PSDs, joint groups with quaternion-represented joints, blend shapes, animated maps, neural
networks, RBF solvers of every distance method, twist/swing, joint behavior metadata);
``metahuman-head`` has the real head's dimensions, ``metahuman-body`` the body's.

Guarantees: the same ``(dimensions, seed, geometry)`` gives the same bytes; every rig passes
:func:`dnarig.validate` with no problem, survives a write/read round trip unchanged and
evaluates without NaN for raw controls in [0, 1] with unit quaternions on the quaternion
inputs. The behavior does not depend on ``geometry``: that flag only fills the geometry layer
(the definition always names the meshes and their blend shape targets).

Each part of the rig draws from its own random stream (derived from the seed and the part's
name), so changing one dimension leaves the unrelated parts as they were.
"""

from __future__ import annotations

import math
import re
import zlib
from dataclasses import dataclass
from typing import Iterator, Sequence, Union

import numpy as np

from .codecs import Ragged
from .model import (DNA, LATEST, Behavior, BlendShapeTarget, ConditionalTable, Definition, Descriptor, Geometry,
                    JointBehaviorMetadata, JointGroup, LODMapping, MachineLearnedBehavior, Mesh, MLOperation,
                    MLTypeData, NeuralNetwork, NeuralNetworkLayer, RBFBehavior, RBFPose, RBFPoseControls, RBFSolver,
                    SkinWeights, TwistSwingBehavior, TwistSwingSetup)

__all__ = ["Dimensions", "TinyDimensions", "SmallDimensions", "HeadDimensions", "BodyDimensions", "PRESETS",
           "preset_dimensions", "synthesize", "describe"]

F32, U16, U32 = np.float32, np.uint16, np.uint32

# RBF enumerations (dna-format.md 6.12-6.17)
EUCLIDEAN, QUATERNION, SWING, TWIST = 0, 1, 2, 3
_METHOD_TAGS = ("euclid", "quat", "swing", "twist")
_U16_LIMIT = 1 << 16


# ==================================================================================== dimensions

@dataclass(frozen=True)
class Dimensions:
    """Every count of a synthetic rig. The subclasses hold the presets' values; derive
    variants with :func:`dataclasses.replace` (e.g. a scaled-down head for quick tests).

    Per-LOD tuples have one entry per LOD (non-increasing); an empty tuple means "all of
    them in every LOD". ``raw`` counts every raw control, the ``4 * quaternion_inputs``
    quaternion components (named ``<joint>.x/.y/.z/.w``) included.
    """

    preset: str = "custom"
    style: str = "face"  # skeleton, names and mesh shape: "face" (a head) or "body"
    lod_count: int = 3
    # controls
    gui: int = 20
    raw: int = 30
    quaternion_inputs: int = 3
    psds: int = 20
    psd_arity_weights: tuple = (6.0, 3.0, 1.0)  # relative frequency of PSD arity 2, 3, 4, ...
    # joints
    joints: int = 30
    joints_per_lod: tuple = (27, 20, 12)
    joint_groups: int = 4
    joint_group_rows: int = 0  # total rows (joint attributes); 0: about 4 per animated joint
    joint_group_values: int = 0  # total matrix values; 0: each group reads part of its input pool
    joint_group_density: float = 0.4  # fraction of non-zero matrix values
    quaternion_joints: int = 0  # animated joints whose rotation representation is quaternion
    # outputs
    blend_shapes: int = 24
    blend_shapes_per_lod: tuple = ()
    animated_maps: int = 8
    animated_maps_per_lod: tuple = ()
    animated_map_rows_per_lod: tuple = ()  # () : two rows per map, every row in every LOD
    # machine learning
    ml_controls: int = 0
    neural_networks: int = 0
    ml_operation_graph: bool = False  # also store the networks as an explicit mlbe graph
    # RBF
    rbf_solvers: int = 2
    rbf_poses: tuple = (3, 6)  # poses per solver, inclusive range
    rbf_pose_controls: int = 0  # 0: one pose control per pose
    rbf_solvers_per_lod: tuple = ()
    rbf_distance_weights: tuple = (0.0, 1.0, 0.0, 0.0)  # euclidean, quaternion, swing, twist
    rbf_interpolative: float = 1.0  # fraction of interpolative (else additive) solvers
    rbf_function_weights: tuple = (1.0, 0.0, 0.0, 0.0, 0.0)  # gaussian, exponential, linear, cubic, quintic
    rbf_automatic_radius: float = 1.0  # fraction of solvers with automatic radius
    rbf_always_normalize: float = 0.0  # fraction of always-normalising solvers
    rbf_pose_input_chance: float = 0.0  # chance that a pose is gated by a raw control
    # twist / swing
    twists: int = 0
    swings: int = 0
    # geometry (used with ``geometry=True``; the definition always names the meshes)
    vertices_per_lod: tuple = (40, 24, 12)  # the main mesh of each LOD
    extra_meshes: tuple = ()  # (name, vertices, number of leading LODs using it)
    max_influences: int = 4

    # ------------------------------------------------------------------ derived counts

    @property
    def expressions(self) -> int:
        """Raw controls that are not quaternion components."""
        return self.raw - 4 * self.quaternion_inputs

    def check(self) -> None:
        """Raise ``ValueError`` for dimensions no valid rig can have."""
        L = self.lod_count
        problems = []
        if self.style not in ("face", "body"):
            problems.append(f"style must be 'face' or 'body', not {self.style!r}")
        if not 1 <= L <= 32:
            problems.append(f"lod_count = {L} must lie in 1..32")
        if self.expressions < 0:
            problems.append(f"raw = {self.raw} is less than 4 * quaternion_inputs = {4 * self.quaternion_inputs}")
        if self.gui and not self.expressions:
            problems.append("GUI controls need expression raw controls to drive")
        if self.psds and self.expressions < 2:
            problems.append("PSDs need at least 2 expression raw controls")
        if self.rbf_solvers and not self.quaternion_inputs and self.expressions < 2:
            problems.append("RBF solvers need quaternion inputs (or >= 2 expression raw controls)")
        if (self.twists or self.swings) and not self.quaternion_inputs:
            problems.append("twists and swings need quaternion inputs")
        if self.neural_networks and (not self.ml_controls or self.ml_controls < self.neural_networks
                                     or not self.expressions):
            problems.append("each neural network needs an ML control to write and expression controls to read")
        if self.rbf_poses[0] < 1 or self.rbf_poses[1] < self.rbf_poses[0]:
            problems.append(f"rbf_poses = {self.rbf_poses} is not a range of positive pose counts")
        per_lod = [("joints_per_lod", self.joints_per_lod, self.joints),
                   ("blend_shapes_per_lod", self.blend_shapes_per_lod, self.blend_shapes),
                   ("animated_maps_per_lod", self.animated_maps_per_lod, self.animated_maps),
                   ("rbf_solvers_per_lod", self.rbf_solvers_per_lod, self.rbf_solvers),
                   ("vertices_per_lod", self.vertices_per_lod, None)]
        for name, values, top in per_lod:
            if values and len(values) != L:
                problems.append(f"{name} has {len(values)} entries, expected one per LOD ({L})")
            elif values and any(b > a for a, b in zip(values, values[1:])) and name != "vertices_per_lod":
                problems.append(f"{name} = {values} must not increase")
            elif values and top is not None and values[0] > top:
                problems.append(f"{name}[0] = {values[0]} exceeds the total {top}")
        if not self.joints or not self.joints_per_lod or self.joints_per_lod[-1] < 1:
            problems.append("every LOD needs at least the root joint")
        if self.vertices_per_lod and min(self.vertices_per_lod) < 5:
            problems.append("meshes need at least 5 vertices")
        rows = self.animated_map_rows_per_lod
        if rows:
            maps = self.animated_maps_per_lod or (self.animated_maps,) * L
            if len(rows) != L or any(b > a for a, b in zip(rows, rows[1:])):
                problems.append("animated_map_rows_per_lod needs one non-increasing entry per LOD")
            else:
                for l in range(L):
                    r_l = rows[l] - (rows[l + 1] if l + 1 < L else 0)
                    m_l = maps[l] - (maps[l + 1] if l + 1 < L else 0)
                    if r_l < m_l or (r_l and not m_l):
                        problems.append(f"animated_map_rows_per_lod: the {m_l} maps whose last LOD is {l} "
                                        f"cannot have {r_l} rows")
                        break
        if not 1 <= self.max_influences <= 64:
            problems.append("max_influences must lie in 1..64")
        controls = self.raw + self.psds + self.ml_controls + max(self.rbf_pose_controls,
                                                                 self.rbf_solvers * self.rbf_poses[1])
        if controls >= _U16_LIMIT or self.joints * 9 >= _U16_LIMIT:
            problems.append("the rig would not fit u16 indices")
        if problems:
            raise ValueError("; ".join(problems))


@dataclass(frozen=True)
class TinyDimensions(Dimensions):
    """A few of everything (the corpus's ``tiny`` rig's shape): quick tests."""

    preset: str = "tiny"
    lod_count: int = 3
    gui: int = 4
    raw: int = 12
    quaternion_inputs: int = 2
    psds: int = 3
    joints: int = 8
    joints_per_lod: tuple = (7, 5, 3)
    joint_groups: int = 2
    quaternion_joints: int = 1
    blend_shapes: int = 5
    blend_shapes_per_lod: tuple = (5, 4, 2)
    animated_maps: int = 2
    animated_maps_per_lod: tuple = (2, 2, 1)
    animated_map_rows_per_lod: tuple = (4, 4, 2)
    ml_controls: int = 3
    neural_networks: int = 1
    rbf_solvers: int = 1
    rbf_poses: tuple = (3, 3)
    rbf_pose_controls: int = 3
    rbf_pose_input_chance: float = 0.3
    twists: int = 1
    swings: int = 1
    vertices_per_lod: tuple = (26, 14, 8)
    extra_meshes: tuple = (("eyeLeft_lod0_mesh", 10, 3),)
    max_influences: int = 4


@dataclass(frozen=True)
class SmallDimensions(Dimensions):
    """Every layer and most variants (all RBF distance methods and kernels, additive and
    interpolative solvers, an explicit ML operation graph, quaternion joints)."""

    preset: str = "small"
    lod_count: int = 3
    gui: int = 20
    raw: int = 30
    quaternion_inputs: int = 3
    psds: int = 20
    joints: int = 30
    joints_per_lod: tuple = (27, 20, 12)
    joint_groups: int = 4
    joint_group_values: int = 1100
    quaternion_joints: int = 6
    blend_shapes: int = 24
    blend_shapes_per_lod: tuple = (24, 16, 8)
    animated_maps: int = 8
    animated_maps_per_lod: tuple = (8, 6, 3)
    animated_map_rows_per_lod: tuple = (16, 12, 6)
    ml_controls: int = 8
    neural_networks: int = 2
    ml_operation_graph: bool = True
    rbf_solvers: int = 5
    rbf_poses: tuple = (3, 6)
    rbf_solvers_per_lod: tuple = (5, 4, 2)
    rbf_distance_weights: tuple = (1.0, 1.0, 1.0, 1.0)
    rbf_interpolative: float = 0.5
    rbf_function_weights: tuple = (1.0, 1.0, 1.0, 1.0, 1.0)
    rbf_automatic_radius: float = 0.5
    rbf_always_normalize: float = 0.5
    rbf_pose_input_chance: float = 0.2
    twists: int = 1
    swings: int = 2
    vertices_per_lod: tuple = (160, 90, 40)
    extra_meshes: tuple = (("eyeLeft_lod0_mesh", 40, 2), ("eyeRight_lod0_mesh", 40, 2))
    max_influences: int = 6


@dataclass(frozen=True)
class HeadDimensions(Dimensions):
    """The real MetaHuman head's dimensions (behavior as in the corpus's
    ``metahuman_scale_behavior`` rig; LOD 0 head mesh of 24,049 vertices)."""

    preset: str = "metahuman-head"
    lod_count: int = 8
    gui: int = 174
    raw: int = 263
    quaternion_inputs: int = 1
    psds: int = 545
    psd_arity_weights: tuple = (301.0, 166.0, 62.0, 14.0, 2.0)
    joints: int = 870
    joints_per_lod: tuple = (713, 529, 397, 283, 84, 70, 41, 26)
    joint_groups: int = 122
    joint_group_rows: int = 3086
    joint_group_values: int = 2_003_332
    joint_group_density: float = 0.35
    blend_shapes: int = 782
    blend_shapes_per_lod: tuple = (782, 640, 520, 400, 220, 160, 90, 50)
    animated_maps: int = 82
    animated_maps_per_lod: tuple = (82, 82, 60, 60, 38, 38, 17, 17)
    animated_map_rows_per_lod: tuple = (217, 217, 160, 160, 101, 101, 45, 45)
    rbf_solvers: int = 1
    rbf_poses: tuple = (37, 37)
    rbf_pose_controls: int = 18
    vertices_per_lod: tuple = (24049, 14644, 5925, 2996, 1730, 1076, 650, 395)
    extra_meshes: tuple = (("teeth_lod0_mesh", 4246, 4), ("eyeLeft_lod0_mesh", 770, 8),
                           ("eyeRight_lod0_mesh", 770, 8))
    max_influences: int = 8


@dataclass(frozen=True)
class BodyDimensions(Dimensions):
    """A MetaHuman-like body: joint quaternions drive 72 RBF solvers whose pose controls
    move corrective joints; twist and swing joints on the limbs."""

    preset: str = "metahuman-body"
    style: str = "body"
    lod_count: int = 4
    gui: int = 0
    raw: int = 176
    quaternion_inputs: int = 44
    psds: int = 0
    joints: int = 342
    joints_per_lod: tuple = (342, 296, 214, 128)
    joint_groups: int = 40
    joint_group_density: float = 0.5
    quaternion_joints: int = 24
    blend_shapes: int = 0
    animated_maps: int = 0
    rbf_solvers: int = 72
    rbf_poses: tuple = (6, 40)
    rbf_pose_controls: int = 0
    rbf_solvers_per_lod: tuple = (72, 72, 50, 30)
    rbf_distance_weights: tuple = (0.1, 0.5, 0.25, 0.15)
    rbf_interpolative: float = 0.7
    rbf_function_weights: tuple = (0.7, 0.1, 0.1, 0.05, 0.05)
    rbf_automatic_radius: float = 0.5
    rbf_always_normalize: float = 0.25
    twists: int = 8
    swings: int = 4
    vertices_per_lod: tuple = (30000, 15000, 6000, 2500)
    max_influences: int = 8


#: preset name -> its dimensions
PRESETS: dict = {d.preset: d for d in (TinyDimensions(), SmallDimensions(), HeadDimensions(), BodyDimensions())}


def preset_dimensions(name: str) -> Dimensions:
    """The :class:`Dimensions` of a preset (``tiny``, ``small``, ``metahuman-head``,
    ``metahuman-body``; ``head`` and ``body`` are accepted too)."""
    key = {"head": "metahuman-head", "body": "metahuman-body"}.get(name, name).replace("_", "-")
    if key not in PRESETS:
        raise ValueError(f"unknown preset {name!r} (choose from {', '.join(PRESETS)})")
    return PRESETS[key]


# ==================================================================================== helpers

class _Streams:
    """Independent, named random streams derived from one seed."""

    def __init__(self, seed: int) -> None:
        self.seed = int(seed) % (1 << 64)

    def __call__(self, name: str) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed, zlib.crc32(name.encode())]))


def _apportion(total: int, weights: Sequence[float]) -> np.ndarray:
    """Split ``total`` into integer parts proportional to ``weights`` (largest remainders)."""
    w = np.asarray(weights, np.float64)
    if total <= 0 or not len(w) or w.sum() <= 0:
        return np.zeros(len(w), np.int64)
    exact = total * w / w.sum()
    parts = np.floor(exact).astype(np.int64)
    rest = total - parts.sum()
    order = np.argsort(-(exact - parts), kind="stable")
    parts[order[:rest]] += 1
    return parts


def _covering_choice(rng: np.random.Generator, count: int, weights: Sequence[float]) -> np.ndarray:
    """``count`` categories drawn by ``weights``, each positive-weight category at least once
    when ``count`` allows (so small rigs still exercise every variant)."""
    w = np.asarray(weights, np.float64)
    positive = np.flatnonzero(w > 0)
    first = rng.permutation(positive)[:count]
    rest = rng.choice(len(w), count - len(first), p=w / w.sum())
    return rng.permutation(np.concatenate([first, rest]).astype(np.int64))


def _lod_mapping(lists: Sequence[Sequence[int]]) -> LODMapping:
    """A :class:`LODMapping` with identical per-LOD lists stored once."""
    seen: dict = {}
    indices, lods = [], []
    for lst in lists:
        a = np.asarray(lst, U16)
        key = a.tobytes()
        if key not in seen:
            seen[key] = len(indices)
            indices.append(a)
        lods.append(seen[key])
    return LODMapping(np.asarray(lods, U16), indices)


def _levels(ranks: np.ndarray, per_lod: Sequence[int]) -> np.ndarray:
    """Lowest-detail LOD of each element from its importance rank (-1: in no LOD)."""
    per = np.asarray(per_lod, np.int64)
    return (ranks[:, None] < per[None, :]).sum(axis=1) - 1


def _unique_names(names: Sequence[str]) -> list:
    """``names`` with repeats made unique by a numeric suffix."""
    out, seen = [], set()
    for n in names:
        m, k = n, 2
        while m in seen:
            m, k = f"{n}{k}", k + 1
        seen.add(m)
        out.append(m)
    return out


def _snake(name: str) -> str:
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name).lower()


def _rotvec_to_quat(rv: np.ndarray) -> np.ndarray:
    """Rotation vectors (radians) -> unit quaternions ``x, y, z, w`` (float64)."""
    rv = np.asarray(rv, np.float64).reshape(-1, 3)
    angle = np.linalg.norm(rv, axis=1)
    axis = np.divide(rv, angle[:, None], out=np.zeros_like(rv), where=angle[:, None] > 0)
    return np.concatenate([axis * np.sin(angle / 2)[:, None], np.cos(angle / 2)[:, None]], axis=1)


def _fibonacci_sphere(n: int, offset: float = 0.0) -> np.ndarray:
    """``n`` roughly evenly spread unit vectors."""
    k = np.arange(n) + 0.5
    y = 1 - 2 * k / max(n, 1)
    r = np.sqrt(np.clip(1 - y * y, 0, 1))
    phi = k * math.pi * (3 - math.sqrt(5)) + offset
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=1)


def _direction(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Unit vectors from azimuth (about +y, 0 = +z front, +90 = +x) and elevation, degrees."""
    az, el = np.radians(azimuth), np.radians(elevation)
    return np.stack([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)], axis=-1)


# ==================================================================================== controls

# (GUI control, raw control of its positive side, raw control of its negative side or "");
# "{S}" is the side (L, R). Raw names get the ``CTRL_expressions.`` prefix.
_GUI_VOCABULARY = (
    ("CTRL_{S}_brow_down.ty", "browDown{S}", ""),
    ("CTRL_{S}_brow_lateral.ty", "browLateral{S}", ""),
    ("CTRL_{S}_brow_raiseIn.ty", "browRaiseIn{S}", ""),
    ("CTRL_{S}_brow_raiseOut.ty", "browRaiseOuter{S}", ""),
    ("CTRL_{S}_eye_blink.ty", "eyeBlink{S}", "eyeWiden{S}"),
    ("CTRL_{S}_eye.ty", "eyeLookUp{S}", "eyeLookDown{S}"),
    ("CTRL_{S}_eye.tx", "eyeLookLeft{S}", "eyeLookRight{S}"),
    ("CTRL_{S}_eye_squintInner.ty", "eyeSquintInner{S}", ""),
    ("CTRL_{S}_eye_cheekRaise.ty", "eyeCheekRaise{S}", ""),
    ("CTRL_{S}_eye_faceScrunch.ty", "eyeFaceScrunch{S}", ""),
    ("CTRL_{S}_eye_eyelidU.ty", "eyeUpperLidUp{S}", "eyeRelax{S}"),
    ("CTRL_{S}_eye_eyelidD.ty", "eyeLowerLidDown{S}", "eyeLowerLidUp{S}"),
    ("CTRL_{S}_eye_pupil.ty", "eyePupilWide{S}", "eyePupilNarrow{S}"),
    ("CTRL_{S}_eye_lidPress.ty", "eyeLidPress{S}", ""),
    ("CTRL_{S}_nose.ty", "noseWrinkle{S}", "noseNostrilDepress{S}"),
    ("CTRL_{S}_nose.tx", "noseNostrilDilate{S}", "noseNostrilCompress{S}"),
    ("CTRL_{S}_nose_nasolabialDeepen.ty", "noseNasolabialDeepen{S}", ""),
    ("CTRL_{S}_nose_wrinkleUpper.ty", "noseWrinkleUpper{S}", ""),
    ("CTRL_C_jaw.ty", "jawOpen", ""),
    ("CTRL_C_jaw.tx", "jawLeft", "jawRight"),
    ("CTRL_C_jaw_fwdBack.ty", "jawBack", "jawFwd"),
    ("CTRL_C_jaw_openExtreme.ty", "jawOpenExtreme", ""),
    ("CTRL_{S}_jaw_clench.ty", "jawClench{S}", ""),
    ("CTRL_{S}_jaw_ChinRaiseD.ty", "jawChinRaiseD{S}", ""),
    ("CTRL_{S}_jaw_ChinRaiseU.ty", "jawChinRaiseU{S}", ""),
    ("CTRL_{S}_jaw_chinCompress.ty", "jawChinCompress{S}", ""),
    ("CTRL_C_mouth.tx", "mouthLeft", "mouthRight"),
    ("CTRL_C_mouth.ty", "mouthUp", "mouthDown"),
    ("CTRL_{S}_mouth_upperLipRaise.ty", "mouthUpperLipRaise{S}", ""),
    ("CTRL_{S}_mouth_lowerLipDepress.ty", "mouthLowerLipDepress{S}", ""),
    ("CTRL_{S}_mouth_cornerPull.ty", "mouthCornerPull{S}", ""),
    ("CTRL_{S}_mouth_stretch.ty", "mouthStretch{S}", ""),
    ("CTRL_{S}_mouth_dimple.ty", "mouthDimple{S}", ""),
    ("CTRL_{S}_mouth_cornerDepress.ty", "mouthCornerDepress{S}", ""),
    ("CTRL_{S}_mouth_pressU.ty", "mouthPressU{S}", ""),
    ("CTRL_{S}_mouth_pressD.ty", "mouthPressD{S}", ""),
    ("CTRL_{S}_mouth_purseU.ty", "mouthLipsPurseU{S}", ""),
    ("CTRL_{S}_mouth_purseD.ty", "mouthLipsPurseD{S}", ""),
    ("CTRL_{S}_mouth_funnelU.ty", "mouthFunnelU{S}", ""),
    ("CTRL_{S}_mouth_funnelD.ty", "mouthFunnelD{S}", ""),
    ("CTRL_{S}_mouth_towardsU.ty", "mouthLipsTowardsU{S}", ""),
    ("CTRL_{S}_mouth_towardsD.ty", "mouthLipsTowardsD{S}", ""),
    ("CTRL_{S}_mouth_lipBiteU.ty", "mouthUpperLipBite{S}", ""),
    ("CTRL_{S}_mouth_lipBiteD.ty", "mouthLowerLipBite{S}", ""),
    ("CTRL_{S}_mouth_tightenU.ty", "mouthLipsTightenU{S}", ""),
    ("CTRL_{S}_mouth_tightenD.ty", "mouthLipsTightenD{S}", ""),
    ("CTRL_{S}_mouth_sharpCornerPull.ty", "mouthSharpCornerPull{S}", ""),
    ("CTRL_{S}_mouth_pushPullU.ty", "mouthLipsPushU{S}", "mouthLipsPullU{S}"),
    ("CTRL_{S}_mouth_pushPullD.ty", "mouthLipsPushD{S}", "mouthLipsPullD{S}"),
    ("CTRL_{S}_mouth_suckBlow.ty", "mouthCheekBlow{S}", "mouthCheekSuck{S}"),
    ("CTRL_{S}_mouth_lipsTogetherU.ty", "mouthLipsTogetherU{S}", ""),
    ("CTRL_{S}_mouth_lipsTogetherD.ty", "mouthLipsTogetherD{S}", ""),
    ("CTRL_{S}_mouth_cornerSharpnessU.ty", "mouthCornerSharpenU{S}", "mouthCornerRounderU{S}"),
    ("CTRL_{S}_mouth_cornerSharpnessD.ty", "mouthCornerSharpenD{S}", "mouthCornerRounderD{S}"),
    ("CTRL_{S}_mouth_lipsRollU.ty", "mouthUpperLipRollIn{S}", "mouthUpperLipRollOut{S}"),
    ("CTRL_{S}_mouth_lipsRollD.ty", "mouthLowerLipRollIn{S}", "mouthLowerLipRollOut{S}"),
    ("CTRL_C_mouth_lipShiftU.ty", "mouthUpperLipShiftLeft", "mouthUpperLipShiftRight"),
    ("CTRL_C_mouth_lipShiftD.ty", "mouthLowerLipShiftLeft", "mouthLowerLipShiftRight"),
    ("CTRL_C_tongue.ty", "tongueUp", "tongueDown"),
    ("CTRL_C_tongue.tx", "tongueLeft", "tongueRight"),
    ("CTRL_C_tongue_roll.ty", "tongueRollUp", "tongueRollDown"),
    ("CTRL_C_tongue_tip.ty", "tongueTipUp", "tongueTipDown"),
    ("CTRL_C_tongue_tip.tx", "tongueTipLeft", "tongueTipRight"),
    ("CTRL_C_tongue_inOut.ty", "tongueOut", "tongueIn"),
    ("CTRL_C_tongue_press.ty", "tonguePress", ""),
    ("CTRL_C_tongue_wideNarrow.ty", "tongueWide", "tongueNarrow"),
    ("CTRL_{S}_ear_up.ty", "earUp{S}", ""),
    ("CTRL_C_neck_swallow.ty", "neckSwallowUp", "neckSwallowDown"),
    ("CTRL_{S}_neck_stretch.ty", "neckStretch{S}", ""),
    ("CTRL_{S}_neck_mastoidContract.ty", "neckMastoidContract{S}", ""),
    ("CTRL_C_teethU.ty", "teethUpU", "teethDownU"),
    ("CTRL_C_teethD.ty", "teethUpD", "teethDownD"),
    ("CTRL_C_teethU.tx", "teethLeftU", "teethRightU"),
    ("CTRL_C_teethD.tx", "teethLeftD", "teethRightD"),
    ("CTRL_C_teeth_fwdBackU.ty", "teethFwdU", "teethBackU"),
    ("CTRL_C_teeth_fwdBackD.ty", "teethFwdD", "teethBackD"),
)
_EXTRA_REGIONS = ("brow", "eye", "nose", "cheek", "mouth", "lip", "jaw", "chin", "tongue", "ear", "neck",
                  "forehead", "temple", "nasolabial")
_EXTRA_ACTIONS = ("raise", "lower", "press", "pull", "push", "stretch", "squeeze", "roll", "curl", "puff",
                  "tighten", "relax", "wrinkle", "dimple", "compress", "shift", "twist", "sneer", "flare", "purse")


def _gui_stream() -> Iterator[tuple]:
    """``(gui name, positive raw base, negative raw base, side)`` without end."""
    def expand(gui: str, pos: str, neg: str) -> Iterator[tuple]:
        if "{S}" in gui:
            for s in "LR":
                yield gui.replace("{S}", s), pos.replace("{S}", s), neg.replace("{S}", s), s
        else:
            yield gui, pos, neg, "C"

    for entry in _GUI_VOCABULARY:
        yield from expand(*entry)
    for action in _EXTRA_ACTIONS:
        for region in _EXTRA_REGIONS:
            yield from expand(f"CTRL_{{S}}_{region}_{action}.ty", f"{region}{action.capitalize()}{{S}}", "")
    k = 1
    while True:
        yield from expand(f"CTRL_{{S}}_extra{k}.ty", f"extra{k}{{S}}", "")
        k += 1


def _side_base(raw_base: str, side: str) -> str:
    return raw_base[:-1] if side in "LR" and raw_base.endswith(side) else raw_base


@dataclass
class _Controls:
    """Names and tables of the control vector ``[raw | psd | ml | rbf]``."""

    gui_names: list
    raw_names: list
    raw_labels: list  # per expression raw: a short snake-case label with its side
    gui_to_raw: ConditionalTable
    quaternion_raws: np.ndarray  # (Q, 4) raw indices of x, y, z, w per quaternion input
    drivers: list  # joint name of each quaternion input


def _segments(rng: np.random.Generator, start: float, end: float, count: int) -> list:
    """Rows ``(from, to, slope, cut)`` of a continuous piecewise-linear ramp from raw 0 at
    GUI value ``start`` to raw 1 at ``end`` in ``count`` pieces (possibly saturating early)."""
    steps = np.arange(1, 20) / 20.0
    t = np.concatenate([[0.0], np.sort(rng.choice(steps, count - 1, replace=False)), [1.0]])
    y = np.concatenate([[0.0], np.sort(rng.choice(steps, count - 1, replace=False)), [1.0]])
    if count > 1 and rng.random() < 0.3:
        y[-2] = 1.0  # reach 1 early and hold
    g = start + t * (end - start)
    rows = []
    for k in range(count):
        g0, g1, y0, y1 = g[k], g[k + 1], y[k], y[k + 1]
        slope = (y1 - y0) / (g1 - g0)
        rows.append((min(g0, g1), max(g0, g1), slope, y0 - slope * g0))
    return rows


def _controls(dims: Dimensions, rng: np.random.Generator) -> _Controls:
    """GUI controls, raw controls and the GUI -> raw table."""
    G, E = dims.gui, dims.expressions
    stream = _gui_stream()
    specs = [list(next(stream)) for _ in range(G)]
    # fit the number of driven raws to E: drop or add second raws per GUI control
    pairs: list = [[(s[1], "pos", s[3])] + ([(s[2], "neg", s[3])] if s[2] else []) for s in specs]
    total = sum(len(p) for p in pairs)
    for p in reversed(pairs):
        if total <= E:
            break
        if len(p) > 1:
            p.pop()
            total -= 1
    k = 0
    order = rng.permutation(G) if G else []
    while total < E and pairs:  # second raws over the upper end of some controls' range
        g = int(order[k % G])
        base, _, side = pairs[g][0]
        suffix = "Extreme" if k < G else f"Extreme{k // G + 1}"
        stem = _side_base(base, side)
        pairs[g].append((stem + suffix + (side if side in "LR" else ""), "extra", side))
        total += 1
        k += 1
    raw_bases, raw_sides, rows = [], [], []
    for g, p in enumerate(pairs):
        for base, kind, side in p:
            if len(raw_bases) < E:
                r = len(raw_bases)
                raw_bases.append(base)
                raw_sides.append(side)
            else:  # more GUI controls than raw controls: share
                r = g % E
            n_seg = int(rng.choice([1, 2, 3], p=[0.4, 0.38, 0.22]))
            if kind == "pos":
                segs = _segments(rng, 0.0, 1.0, n_seg)
            elif kind == "neg":
                segs = _segments(rng, 0.0, -1.0, n_seg)[::-1]
            else:
                segs = _segments(rng, float(rng.choice([0.5, 0.6, 0.7, 0.75])), 1.0, 1)
            rows += [(g, r) + s for s in segs]
    while len(raw_bases) < E:  # no GUI control drives them (a rig without GUI controls)
        _, base, _, side = next(stream)
        raw_bases.append(base)
        raw_sides.append(side)
    raw_bases = _unique_names(raw_bases)
    raw_names = [f"CTRL_expressions.{b}" for b in raw_bases]
    labels = [_snake(_side_base(b, s)) + f"_{s}" for b, s in zip(raw_bases, raw_sides)]
    drivers = _driver_names(dims)
    quats = np.arange(E, E + 4 * len(drivers)).reshape(-1, 4)
    raw_names += [f"{d}.{c}" for d in drivers for c in "xyzw"]
    a = np.asarray(rows, np.float64).reshape(-1, 6)
    table = ConditionalTable(a[:, 0].astype(U16), a[:, 1].astype(U16), a[:, 2].astype(F32), a[:, 3].astype(F32),
                             a[:, 4].astype(F32), a[:, 5].astype(F32))
    return _Controls([s[0] for s in specs], raw_names, labels, table, quats.astype(np.int64), drivers)


# ---------------------------------------------------------------------------------- PSDs

@dataclass
class _PSDs:
    rows: np.ndarray
    columns: np.ndarray
    values: np.ndarray
    inputs: list  # per PSD: its raw control indices


def _psds(dims: Dimensions, rng: np.random.Generator) -> _PSDs:
    """Corrective controls: products of 2-6 distinct expression raw controls."""
    P, E, R = dims.psds, dims.expressions, dims.raw
    if not P:
        z = np.zeros(0, U16)
        return _PSDs(z, z, np.zeros(0, F32), [])
    weights = list(dims.psd_arity_weights) or [1.0]
    counts = _apportion(P, weights)
    arity = np.repeat(np.arange(2, 2 + len(counts)), counts)
    arity = np.minimum(rng.permutation(arity), E)
    picks = np.argsort(rng.random((P, E)), axis=1)[:, :int(arity.max())]
    seen, inputs = set(), []
    for k in range(P):
        combo = tuple(sorted(picks[k, :arity[k]].tolist()))
        tries = 0
        while combo in seen and tries < 20:
            combo = tuple(sorted(rng.choice(E, arity[k], replace=False).tolist()))
            tries += 1
        seen.add(combo)
        inputs.append(combo)
    rows = np.repeat(np.arange(R, R + P), arity)
    columns = np.concatenate([np.asarray(c) for c in inputs])
    values = np.ones(len(columns), F32)
    starts = np.concatenate([[0], np.cumsum(arity)[:-1]])
    boosted = rng.random(P) < 0.1
    values[starts[boosted]] = rng.choice([1.5, 2.0, 4.0], int(boosted.sum()))
    return _PSDs(rows.astype(U16), columns.astype(U16), values, [list(c) for c in inputs])


# ---------------------------------------------------------------------------------- ML

def _ml(dims: Dimensions, rng: np.random.Generator, ml_offset: int, mesh_count: int) -> MachineLearnedBehavior:
    """Small dense networks reading expression controls and writing the ML controls."""
    M, N, E, L = dims.ml_controls, dims.neural_networks, dims.expressions, dims.lod_count
    regions = ("mouth", "eyes", "brows", "cheeks", "nose")
    if not M:
        return MachineLearnedBehavior()
    names = [f"ML_head_{regions[k % len(regions)]}_pc{k:02d}" for k in range(M)]
    nets = []
    outs = np.array_split(np.arange(M), max(N, 1)) if N else []
    for n in range(N):
        width = int(rng.integers(2, min(6, E) + 1))
        inputs = np.sort(rng.choice(E, width, replace=False))
        outputs = ml_offset + outs[n]
        hidden = int(rng.integers(3, 7))
        sizes = [width, hidden, len(outputs)]
        layers = []
        for k in range(2):
            function = int(rng.choice([1, 2, 3, 4])) if k == 0 else int(rng.choice([0, 3]))
            params = np.array([0.1], F32) if function == 2 else np.zeros(0, F32)
            w = (rng.standard_normal((sizes[k + 1], sizes[k])) / math.sqrt(sizes[k])).astype(F32)
            b = (0.1 * rng.standard_normal(sizes[k + 1])).astype(F32)
            layers.append(NeuralNetworkLayer(b, w.reshape(-1), function, params))
        nets.append(NeuralNetwork(outputs.astype(U16), inputs.astype(U16), layers))
    lists = [list(range(N)) if l < max(L - 1, 1) else list(range((N + 1) // 2)) for l in range(L)]
    mapping = _lod_mapping(lists)
    region_names = [[regions[n % len(regions)] for n in range(N)]] if mesh_count else []
    region_nets = [[np.array([n], U16) for n in range(N)]] if mesh_count else []
    ml = MachineLearnedBehavior(control_names=names, lod_neural_network_mapping=mapping,
                                mesh_region_names=region_names, mesh_region_network_indices=region_nets,
                                neural_networks=nets)
    if dims.ml_operation_graph and N:
        none = np.zeros(0, U16)
        gather = [MLOperation(np.asarray(net.input_indices, U32), none, none, 1) for net in nets]
        mlp = [MLOperation(np.array([n], U32), np.array([0], U16), np.array([n], U16), 3) for n in range(N)]
        scatter = [MLOperation(np.asarray(net.output_indices, U32), np.array([1], U16), np.array([n], U16), 2)
                   for n, net in enumerate(nets)]
        ml.type_data = [MLTypeData([mapping, mapping, mapping], [gather, mlp, scatter])]
    return ml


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


# ==================================================================================== the builder

class _Builder:
    """Builds one rig; every part draws from its own stream."""

    def __init__(self, dims: Dimensions, seed: int, geometry: bool) -> None:
        dims.check()
        self.dims, self.seed, self.with_geometry = dims, int(seed), bool(geometry)
        self.rng = _Streams(seed)

    # ------------------------------------------------------------------ the rig

    def build(self) -> DNA:
        """Every layer, in dependency order (controls, RBF, skeleton, joint groups, outputs)."""
        d = self.dims
        L = d.lod_count
        self.ctl = _controls(d, self.rng("controls"))
        self.psd = _psds(d, self.rng("psds"))
        self.R, self.P, self.M = d.raw, d.psds, d.ml_controls
        self.mesh_names, mesh_lods = self._mesh_names()
        self.ml = _ml(d, self.rng("ml"), self.R + self.P, len(self.mesh_names))
        self.rbf = self._rbf(self.rng("rbf"))
        self.Q = len(self.rbf.pose_control_names)
        self.C = self.R + self.P + self.M + self.Q
        self.shape = (_BodyShape if d.style == "body" else _HeadShape)(self.rng("shape"))
        self.skeleton = (_body_skeleton(d, self.rng("skeleton"), self.ctl.drivers) if d.style == "body"
                         else _face_skeleton(d, self.rng("skeleton"), self.shape))
        sk = self.skeleton
        order = np.argsort(sk.importance, kind="stable")
        ranks = np.empty(d.joints, np.int64)
        ranks[order] = np.arange(d.joints)
        self.joint_level = _levels(ranks, d.joints_per_lod)
        lod_joints = [np.flatnonzero(self.joint_level >= l) for l in range(L)]
        twist_swing = self._twist_swing(self.rng("twist_swing"))
        groups, quat_joints = self._joint_groups(self.rng("joint_groups"), twist_swing)
        bs_in, bs_out, bs_lods, bs_names, self.bs_level = self._blend_shapes(self.rng("blend_shapes"))
        am_lods, am_table, am_names, am_lists = self._animated_maps(self.rng("animated_maps"))
        mesh_bs = self._mesh_blend_shapes()

        translations = sk.world - sk.world[sk.parents]
        translations[0] = sk.world[0]
        rotations = np.zeros((d.joints, 3))
        leaf = np.ones(d.joints, bool)
        leaf[sk.parents[1:]] = False
        leaf[0] = False
        rng = self.rng("neutral")
        rotations[leaf] = rng.uniform(-6.0, 6.0, (int(leaf.sum()), 3))
        rotations = np.round(rotations, 3)

        definition = Definition(
            lod_joint_mapping=_lod_mapping(lod_joints),
            lod_blend_shape_mapping=_lod_mapping([np.flatnonzero(self.bs_level >= l) for l in range(L)]),
            lod_animated_map_mapping=_lod_mapping(am_lists),
            lod_mesh_mapping=_lod_mapping(mesh_lods),
            gui_control_names=self.ctl.gui_names, raw_control_names=self.ctl.raw_names, joint_names=sk.names,
            blend_shape_channel_names=bs_names, animated_map_names=am_names, mesh_names=self.mesh_names,
            mesh_blend_shape_mesh_indices=np.asarray([m for m, _ in mesh_bs], U16),
            mesh_blend_shape_channel_indices=np.asarray([c for _, c in mesh_bs], U16),
            joint_hierarchy=sk.parents.astype(U16),
            neutral_joint_translations=np.round(translations, 4).astype(F32),
            neutral_joint_rotations=rotations.astype(F32))
        behavior = Behavior(
            psd_count=self.P, gui_to_raw=self.ctl.gui_to_raw,
            psd_rows=self.psd.rows, psd_columns=self.psd.columns, psd_values=self.psd.values,
            joint_row_count=9 * d.joints, joint_column_count=self.C, joint_groups=groups,
            blend_shape_lods=bs_lods, blend_shape_input_indices=bs_in, blend_shape_output_indices=bs_out,
            animated_map_lods=am_lods, animated_maps=am_table)
        reps = np.zeros((d.joints, 3), U16)
        reps[quat_joints, 1] = 1
        descriptor = Descriptor(
            name=d.preset, archetype=5, gender=2, age=35,
            metadata=[("generator", "dnarig.synth"), ("preset", d.preset), ("seed", str(self.seed))],
            translation_unit=0, rotation_unit=0, coordinate_system=(1, 2, 4), lod_count=L, db_max_lod=0,
            db_complexity="Base", db_name=f"dnarig_synth_{d.preset}")
        geometry = self._geometry(lod_joints, mesh_bs) if self.with_geometry else Geometry()
        return DNA(version=LATEST, descriptor=descriptor, definition=definition, behavior=behavior,
                   geometry=geometry, ml=self.ml, rbf=self.rbf, twist_swing=twist_swing,
                   joint_behavior_metadata=JointBehaviorMetadata(reps))

    # ------------------------------------------------------------------ RBF

    def _rbf(self, rng: np.random.Generator) -> RBFBehavior:
        """Solvers over the quaternion inputs (or expression controls), their poses and pose
        controls (each solver writes its own block of pose controls)."""
        d = self.dims
        S, L = d.rbf_solvers, d.lod_count
        if not S:
            return RBFBehavior(lod_solver_mapping=_lod_mapping([[] for _ in range(L)]))
        Qn = len(self.ctl.drivers)
        methods = np.asarray(d.rbf_distance_weights, np.float64)
        if not Qn:
            methods = np.array([1.0, 0, 0, 0])
        # solvers: one per driver first, then more on the leading drivers with other methods
        drivers = [s % Qn for s in range(S)] if Qn else [-1] * S
        counts = rng.integers(d.rbf_poses[0], d.rbf_poses[1] + 1, S)
        kinds = []
        method_of = _covering_choice(rng, S, methods)
        interpolative_of = _covering_choice(rng, S, (1 - d.rbf_interpolative, d.rbf_interpolative))
        function_of = _covering_choice(rng, S, d.rbf_function_weights)
        automatic_of = _covering_choice(rng, S, (1 - d.rbf_automatic_radius, d.rbf_automatic_radius))
        always_of = _covering_choice(rng, S, (1 - d.rbf_always_normalize, d.rbf_always_normalize))
        for s in range(S):
            method = int(method_of[s])
            on_expressions = drivers[s] < 0 or (method == EUCLIDEAN and d.expressions >= 2 and rng.random() < 0.5)
            if on_expressions:
                method = EUCLIDEAN
            if method == TWIST:  # rotations about one axis: keep them well apart
                counts[s] = min(counts[s], max(d.rbf_poses[0], 12))
            kinds.append((method, on_expressions))
        solvers, poses, pose_controls, control_names = [], [], [], []
        Q_total = d.rbf_pose_controls
        n_controls = (counts if not Q_total else np.maximum(_apportion(Q_total, counts), 1))
        base = self.R + self.P + d.ml_controls
        used_names: set = set()
        for s in range(S):
            method, on_expressions = kinds[s]
            drv = drivers[s]
            n = int(counts[s])
            if on_expressions:
                width = min(d.expressions, int(rng.integers(2, 4)))
                inputs = np.sort(rng.choice(d.expressions, width, replace=False))
                targets, labels = self._grid_targets(n, width, rng)
                stem = "RBF_" + "_".join(self.ctl.raw_labels[i] for i in inputs[:2])
            else:
                inputs = self.ctl.quaternion_raws[drv]
                targets, labels = _pose_targets(n, method, 0, rng)
                stem = f"RBF_{self.ctl.drivers[drv]}" + ("" if s < Qn else f"_{_METHOD_TAGS[method]}")
            name = _unique_names(sorted(used_names) + [stem])[-1]
            used_names.add(name)
            interpolative, automatic = bool(interpolative_of[s]), bool(automatic_of[s])
            first_pose = len(poses)
            for k in range(n):
                scale = 1.0 if rng.random() > 0.15 else float(rng.choice([0.5, 1.5]))
                poses.append(RBFPose(f"{name}_{labels[k]}", scale))
            # pose controls of this solver: pose k writes control k mod m (and sometimes a second one)
            m = int(n_controls[s])
            first_control = base + len(control_names)
            if m == n:
                control_names += [f"{p.name}" for p in poses[first_pose:]]
            else:
                control_names += [f"{name}_pose{c:02d}" for c in range(m)]
            for k in range(n):
                outs, weights = [first_control + k % m], [1.0]
                extra = [first_control + c for c in range(n, m) if c % n == k]
                outs += extra
                weights += [1.0] * len(extra)
                if m > 1 and rng.random() < 0.25:
                    other = first_control + int(rng.integers(m))
                    if other not in outs:
                        outs.append(other)
                        weights.append(float(rng.choice([0.3, 0.5, 0.8])))
                gate = (np.array([int(rng.integers(d.expressions))], U16)
                        if d.expressions and rng.random() < d.rbf_pose_input_chance else np.zeros(0, U16))
                pose_controls.append(RBFPoseControls(gate, np.asarray(outs, U16), np.asarray(weights, F32)))
            solvers.append(RBFSolver(
                name=name, raw_control_indices=np.asarray(inputs, U16),
                pose_indices=np.arange(first_pose, first_pose + n, dtype=U16),
                raw_control_values=targets.astype(F32).reshape(-1),
                radius=float(rng.choice([30.0, 45.0, 60.0, 90.0])), weight_threshold=0.001,
                solver_type=int(interpolative), automatic_radius=0 if automatic else 1, distance_method=method,
                normalize_method=int(always_of[s]), function_type=int(function_of[s]), twist_axis=0))
        per_lod = d.rbf_solvers_per_lod or (S,) * L
        lists = [list(range(per_lod[l])) for l in range(L)]
        return RBFBehavior(lod_solver_mapping=_lod_mapping(lists), solvers=solvers, poses=poses,
                           pose_control_names=_unique_names(control_names), pose_controls=pose_controls)

    @staticmethod
    def _grid_targets(n: int, width: int, rng: np.random.Generator) -> tuple:
        """``n`` distinct targets in [0, 1]^width (the first at 0) for Euclidean solvers."""
        levels = max(2, math.ceil(n ** (1.0 / width)) + 1)
        grid = np.stack(np.meshgrid(*[np.linspace(0, 1, levels)] * width, indexing="ij"), -1).reshape(-1, width)
        pick = np.concatenate([[0], 1 + rng.permutation(len(grid) - 1)[:n - 1]])
        return grid[pick], [f"p{k:02d}" for k in range(n)]

    # ------------------------------------------------------------------ twist / swing

    def _twist_swing(self, rng: np.random.Generator) -> TwistSwingBehavior:
        d, sk = self.dims, self.skeleton
        index = {n: i for i, n in enumerate(sk.names)}
        drivers = {n: k for k, n in enumerate(self.ctl.drivers)}
        taken: set = set()
        fallback = [j for j in list(np.flatnonzero(sk.structural & ~sk.animated)) + list(np.flatnonzero(~sk.structural))
                    if j != 0]

        def setups(count: int, specs: tuple, weights: tuple) -> list:
            out = []
            planned = [(drv, outs) for drv_t, outs_t in specs for drv, outs in
                       zip(_sided(drv_t), zip(*[_sided(o) for o in outs_t]))]
            for k in range(count):
                drv_name, outs = planned[k] if k < len(planned) else ("", ())
                joints = [index[o] for o in outs if o in index and index[o] not in taken]
                q = drivers.get(drv_name, k % len(self.ctl.drivers))
                if not joints:
                    free = [j for j in fallback if j not in taken] or [j for j in range(1, d.joints)] or [0]
                    joints = [free[int(rng.integers(min(len(free), 4)))]]
                taken.update(joints)
                w = np.asarray(weights[:len(joints)] if len(joints) <= len(weights) else
                               rng.uniform(0.25, 1.0, len(joints)), F32)
                out.append(TwistSwingSetup(w, np.asarray(joints, U16), self.ctl.quaternion_raws[q].astype(U16), 0))
            return out

        return TwistSwingBehavior(twists=setups(d.twists, _TWIST_SPECS, (0.33, 0.66)),
                                  swings=setups(d.swings, _SWING_SPECS, (0.5,)))

    # ------------------------------------------------------------------ joint groups

    def _joint_groups(self, rng: np.random.Generator, ts: TwistSwingBehavior) -> tuple:
        """Dense joint-matrix blocks: rows = attributes of animated LOD 0 joints (per group,
        the joints that stay longest first, attributes ascending), columns = controls."""
        d, sk = self.dims, self.skeleton
        J = d.joints
        in_lod0 = self.joint_level >= 0
        ts_out = set()
        for s in ts.twists + ts.swings:
            ts_out.update(np.asarray(s.output_joint_indices).tolist())
        excluded = np.zeros(J, bool)
        excluded[list(ts_out)] = True
        cand = np.flatnonzero(sk.animated & in_lod0 & ~excluded)
        if not len(cand):
            cand = np.flatnonzero(in_lod0 & ~excluded & (np.arange(J) > 0))
        G = min(d.joint_groups, len(cand))
        if not G:
            return [], np.zeros(0, np.int64)
        n = len(cand)
        target_rows = d.joint_group_rows or 4 * n
        target_rows = int(np.clip(target_rows, n, 9 * n))
        k = np.clip(np.rint(rng.normal(target_rows / n, 1.3, n)), 1, 9).astype(np.int64)
        while k.sum() != target_rows:
            diff = target_rows - int(k.sum())
            ok = np.flatnonzero(k < 9) if diff > 0 else np.flatnonzero(k > 1)
            pick = rng.choice(ok, min(abs(diff), len(ok)), replace=False)
            k[pick] += 1 if diff > 0 else -1
        # quaternion-represented joints: animated joints with all three rotation rows
        eligible = np.flatnonzero(k >= 3)
        nq = min(d.quaternion_joints, len(eligible))
        quat = np.sort(rng.choice(eligible, nq, replace=False)) if nq else np.zeros(0, np.int64)
        attr_weight = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.25, 0.25, 0.25])
        keys = rng.random((n, 9)) ** (1.0 / attr_weight)
        keys[quat, 3:6] = 2.0
        rank = np.argsort(np.argsort(-keys, axis=1), axis=1)
        attrs_mask = rank < k[:, None]
        # partition the candidates (in index order) into G groups along region boundaries
        labels = sk.region[cand]
        bounds = np.flatnonzero(labels[1:] != labels[:-1]) + 1
        if len(bounds) >= G - 1:
            cuts = np.sort(rng.choice(bounds, G - 1, replace=False))
        else:
            rest = np.setdiff1d(np.arange(1, n), bounds)
            cuts = np.sort(np.concatenate([bounds, rng.choice(rest, G - 1 - len(bounds), replace=False)]))
        members = np.split(np.arange(n), cuts)
        # controls each group may read
        pool = np.concatenate([np.arange(d.expressions), np.arange(self.R, self.C)]).astype(np.int64)
        pose_of_driver = self._pose_controls_by_driver()
        rows_of = [int(k[m].sum()) for m in members]
        preferred = []
        for m in members:
            regs = np.unique(sk.region[cand[m]])
            pref = [pose_of_driver.get(int(r), []) for r in regs] if d.style == "body" else []
            preferred.append(np.unique(np.concatenate([np.asarray(p, np.int64) for p in pref]))
                             if pref and sum(map(len, pref)) else np.zeros(0, np.int64))
        if not len(pool):
            return [], np.zeros(0, np.int64)
        cols = self._column_counts(rng, rows_of, preferred, len(pool))
        groups = []
        scale = np.array([0.6, 0.6, 0.6, 6.0, 6.0, 6.0, 0.08, 0.08, 0.08])
        for g, m in enumerate(members):
            joints = cand[m]
            order = np.lexsort((joints, -self.joint_level[joints]))
            joints, mask = joints[order], attrs_mask[m][order]
            row_joint = np.repeat(joints, mask.sum(axis=1))
            row_attr = np.nonzero(mask)[1]
            outputs = row_joint * 9 + row_attr
            pref = preferred[g]
            others = np.setdiff1d(pool, pref)
            extra = max(0, cols[g] - len(pref))
            inputs = np.sort(np.concatenate([pref[:cols[g]], rng.choice(others, min(extra, len(others)),
                                                                         replace=False)]))
            r, c = len(outputs), len(inputs)
            values = rng.standard_normal((r, c)) * scale[row_attr][:, None]
            nonzero = rng.random((r, c)) < d.joint_group_density
            empty = ~nonzero.any(axis=1)
            nonzero[np.flatnonzero(empty), rng.integers(c, size=int(empty.sum()))] = True
            values = np.where(nonzero, np.round(values, 4), 0.0)
            values[nonzero & (values == 0)] = 1e-4
            level = self.joint_level[row_joint]
            lods = np.array([(level >= l).sum() for l in range(d.lod_count)], U16)
            groups.append(JointGroup(lods=lods, input_indices=inputs.astype(U16), output_indices=outputs.astype(U16),
                                     values=values.astype(F32).reshape(-1),
                                     joint_indices=np.unique(joints).astype(U16)))
        return groups, np.sort(cand[quat])

    def _pose_controls_by_driver(self) -> dict:
        """Region label (driver rank of body correctives) -> the pose controls its solvers write."""
        out: dict = {}
        drivers = {tuple(q.tolist()): k for k, q in enumerate(self.ctl.quaternion_raws)}
        for s in self.rbf.solvers:
            k = drivers.get(tuple(np.asarray(s.raw_control_indices).tolist()))
            if k is None:
                continue
            for p in np.asarray(s.pose_indices):
                out.setdefault(k, []).extend(np.asarray(self.rbf.pose_controls[p].output_control_indices).tolist())
        return out

    def _column_counts(self, rng: np.random.Generator, rows: list, preferred: list, pool: int) -> np.ndarray:
        """Columns per group: hit ``joint_group_values`` when given, else about half the pool
        (body: the group's own pose controls)."""
        target = self.dims.joint_group_values
        rows_a = np.asarray(rows, np.float64)
        low = np.array([max(1, min(len(p), pool)) for p in preferred])
        if not target:
            if self.dims.style == "body":
                return np.where(low > 1, low, np.maximum(1, np.rint(pool * rng.uniform(0.05, 0.2, len(rows))))
                                ).astype(np.int64)
            return np.clip(np.rint(pool * rng.uniform(0.3, 0.6, len(rows))), low, pool).astype(np.int64)
        f = rng.uniform(0.6, 1.4, len(rows))

        def total(s: float) -> tuple:
            c = np.clip(np.rint(s * f), low, pool)
            return float((rows_a * c).sum()), c

        lo, hi = 0.0, float(pool) * 4
        for _ in range(60):
            mid = (lo + hi) / 2
            if total(mid)[0] < target:
                lo = mid
            else:
                hi = mid
        v, c = total(hi)
        # fine-tune one column at a time towards the target
        for g in np.argsort(-rows_a):
            while v - rows_a[g] >= target and c[g] > low[g]:
                c[g] -= 1
                v -= rows_a[g]
        return c.astype(np.int64)

    # ------------------------------------------------------------------ blend shapes

    def _blend_shapes(self, rng: np.random.Generator) -> tuple:
        """Channels driven by expression raws, RBF pose controls, ML controls and PSDs (in
        that order of importance for the LODs); rows ordered so each LOD's are a prefix."""
        d = self.dims
        B, E, L = d.blend_shapes, d.expressions, d.lod_count
        sources: list = []  # (input control, name, category)
        for i in range(E):
            sources.append((i, self.ctl.raw_labels[i], 0))
        for q, name in enumerate(self.rbf.pose_control_names):
            sources.append((self.R + self.P + self.M + q, name, 1))
        for m, name in enumerate(self.ml.control_names):
            sources.append((self.R + self.P + m, _snake(name.replace("ML_", "")), 1))
        for p, inputs in enumerate(self.psd.inputs):
            sources.append((self.R + p, "_".join(self.ctl.raw_labels[i] for i in inputs), 2))
        if not B:
            z = np.zeros(0, U16)
            return z, z, np.zeros(L, U16), [], np.zeros(0, np.int64)
        picked = [sources[i] for i in range(min(B, len(sources)))]
        k = 0
        while len(picked) < B:  # more channels than sources: second shapes of the expressions
            src = sources[k % len(sources)]
            picked.append((src[0], src[1] + "_alt", 3))
            k += 1
        # channels numbered by importance, so that every LOD's channels are an index prefix
        # (LOD-filtered loads keep the outputs' numbers, dna-format.md 10.4)
        category = np.array([c for _, _, c in picked])
        picked = [picked[i] for i in np.argsort(category * 10.0 + rng.random(B), kind="stable")]
        level = _levels(np.arange(B), d.blend_shapes_per_lod or (B,) * L)
        rows = np.flatnonzero(level >= 0)
        lods = np.array([(level >= l).sum() for l in range(L)], U16)
        inputs = np.array([picked[c][0] for c in rows], np.int64)
        names = _unique_names([p[1] for p in picked])
        return inputs.astype(U16), rows.astype(U16), lods, names, level

    # ------------------------------------------------------------------ animated maps

    def _animated_maps(self, rng: np.random.Generator) -> tuple:
        """Wrinkle-map style outputs: each map a few ramp rows over expression controls and PSDs."""
        d = self.dims
        A, L = d.animated_maps, d.lod_count
        empty_table = ConditionalTable(np.zeros(0, U16), np.zeros(0, U16), *[np.zeros(0, F32)] * 4)
        if not A:
            return np.zeros(L, U16), empty_table, [], [[] for _ in range(L)]
        maps_per_lod = np.asarray(d.animated_maps_per_lod or (A,) * L, np.int64)
        rows_per_lod = np.asarray(d.animated_map_rows_per_lod or tuple(2 * m for m in maps_per_lod), np.int64)
        level = _levels(np.arange(A), maps_per_lod)  # numbered by importance, as the channels
        # rows of the maps whose last LOD is l: (rows_per_lod[l] - rows_per_lod[l + 1]), at least one each
        row_count = np.zeros(A, np.int64)
        for l in range(L):
            here = np.flatnonzero(level == l)
            rows = int(rows_per_lod[l] - (rows_per_lod[l + 1] if l + 1 < L else 0))
            if len(here):
                row_count[here] = 1 + np.bincount(rng.integers(len(here), size=max(rows - len(here), 0)),
                                                  minlength=len(here))
        pool = np.concatenate([np.arange(d.expressions), np.arange(self.R, self.R + self.P)]).astype(np.int64)
        order = np.flatnonzero(level >= 0)
        cols = {k: [] for k in ("in", "out", "from", "to", "slope", "cut")}
        for m in order:
            n = int(row_count[m])
            inputs = rng.choice(pool, min(n, len(pool)), replace=False) if len(pool) else np.zeros(0, np.int64)
            for i in np.sort(inputs):
                start = float(rng.choice([0.0, 0.0, 0.2, 0.4]))
                slope = float(rng.choice([1.0, 1.25, 1.5, 2.0])) / (1.0 - start)
                cols["in"].append(i)
                cols["out"].append(m)
                cols["from"].append(start)
                cols["to"].append(1.0)
                cols["slope"].append(slope)
                cols["cut"].append(-slope * start)
        table = ConditionalTable(np.asarray(cols["in"], U16), np.asarray(cols["out"], U16),
                                 np.asarray(cols["from"], F32), np.asarray(cols["to"], F32),
                                 np.asarray(cols["slope"], F32), np.asarray(cols["cut"], F32))
        outs = np.asarray(cols["out"], np.int64)
        lods = np.array([np.count_nonzero(level[outs] >= l) for l in range(L)], U16)
        labels = self.ctl.raw_labels or ["map"]
        prefix = "head" if d.style == "face" else "body"
        pick = rng.permutation(max(len(labels), A))
        names = _unique_names([f"{prefix}_wm{1 + m % 3}_{labels[pick[m] % len(labels)]}" for m in range(A)])
        return lods, table, names, [np.flatnonzero(level >= l) for l in range(L)]

    # ------------------------------------------------------------------ meshes

    def _mesh_names(self) -> tuple:
        d = self.dims
        L = d.lod_count
        stem = "head" if d.style == "face" else "body"
        names = [f"{stem}_lod{l}_mesh" for l in range(L)] + [e[0] for e in d.extra_meshes]
        lists = [[l] + [L + k for k, e in enumerate(d.extra_meshes) if l < e[2]] for l in range(L)]
        return names, lists

    def _mesh_blend_shapes(self) -> list:
        """``(mesh, channel)`` pairs: the main mesh of LOD ``l`` has a target for every
        channel of LOD ``l``."""
        pairs = []
        for l in range(self.dims.lod_count):
            pairs += [(l, int(c)) for c in np.flatnonzero(self.bs_level >= l)]
        return pairs

    def _geometry(self, lod_joints: list, mesh_bs: list) -> Geometry:
        d, sk = self.dims, self.skeleton
        L = d.lod_count
        rng = self.rng("geometry")
        channels = d.blend_shapes
        # per channel: a centre direction, an angular radius, amplitudes (shared by all LODs)
        ch_az = rng.uniform(-100, 100, channels)
        ch_el = rng.uniform(-55, 45, channels)
        ch_dir = _direction(ch_az, ch_el)
        ch_radius = np.radians(rng.uniform(8, 30, channels))
        ch_normal = rng.uniform(-0.6, 0.6, channels)
        ch_shift = rng.normal(0, 0.3, (channels, 3))
        meshes = []
        for l in range(L):
            n = int(d.vertices_per_lod[l]) if d.vertices_per_lod else 40
            targets = [c for m, c in mesh_bs if m == l]
            meshes.append(self._surface(n, self.shape, lod_joints[l], targets, ch_dir, ch_radius, ch_normal,
                                        ch_shift, rng))
        index = {n: i for i, n in enumerate(sk.names)}
        for name, n, lods in d.extra_meshes:
            joints = lod_joints[min(lods, L) - 1] if lods else lod_joints[0]
            if "eye" in name.lower():
                side = "R" if "right" in name.lower() else "L"
                j = index.get(f"FACIAL_{side}_Eye")
                center = sk.world[j] if j is not None else self.shape.center + [3.2 * (1 if side == "L" else -1), 1, 6]
                shape = _Ball(center, (1.2, 1.2, 1.2))
            else:
                shape = _Ball(self.shape.center + np.array([0.0, -6.0, 5.5]), (2.6, 1.3, 2.2))
            meshes.append(self._surface(int(n), shape, joints, [], ch_dir, ch_radius, ch_normal, ch_shift, rng))
        return Geometry(meshes)

    def _surface(self, n: int, shape: "_HeadShape", joints: np.ndarray, targets: list, ch_dir: np.ndarray,
                 ch_radius: np.ndarray, ch_normal: np.ndarray, ch_shift: np.ndarray,
                 rng: np.random.Generator) -> Mesh:
        """One closed mesh of ``n`` vertices: UVs, normals, quads and triangles, skin weights
        to the nearest ``joints`` and sparse blend shape targets."""
        dirs, uvs, polys = _sphere_topology(n, rng)
        pos = shape.point(dirs)
        # winding: counter-clockwise seen from outside (normals point away from the centre)
        for poly in polys:
            p = pos[poly[:, :, 0]]
            nrm = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            flip = np.einsum("ij,ij->i", nrm, p[:, 0] - shape.center) < 0
            poly[flip] = poly[flip, ::-1]
        normals = np.zeros_like(pos)
        for poly in polys:
            p = pos[poly[:, :, 0]]
            m = poly.shape[1]
            if m == 4:
                fn = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
            else:
                fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            for c in range(m):
                np.add.at(normals, poly[:, c, 0], fn)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        # layouts: unique (position, uv) corner pairs; normal index = position index
        corners = np.concatenate([poly.reshape(-1, 2) for poly in polys])
        key = corners[:, 0] * len(uvs) + corners[:, 1]
        uniq, inverse = np.unique(key, return_inverse=True)
        offsets = np.concatenate([[0], np.cumsum(np.concatenate([np.full(len(p), p.shape[1]) for p in polys]))])
        faces = Ragged(inverse.astype(U32), offsets.astype(np.int64))
        lay_pos = (uniq // len(uvs)).astype(U32)
        skin = _skin(pos, self.skeleton.world, np.asarray(joints, np.int64), self.dims.max_influences)
        bst = []
        for c in targets:
            cosang = dirs @ ch_dir[c]
            inside = np.flatnonzero(cosang > math.cos(ch_radius[c]))
            if not len(inside):
                inside = np.array([int(np.argmax(cosang))])
            t = np.arccos(np.clip(cosang[inside], -1, 1)) / ch_radius[c]
            fall = np.clip(1 - t * t, 0, 1) ** 2
            delta = fall[:, None] * (ch_normal[c] * normals[inside] + ch_shift[c])
            bst.append(BlendShapeTarget(np.round(delta, 5).astype(F32), inside.astype(U32), int(c)))
        return Mesh(positions=np.round(pos, 4).astype(F32), texture_coordinates=np.round(uvs, 5).astype(F32),
                    normals=normals.astype(F32), layout_positions=lay_pos,
                    layout_texture_coordinates=(uniq % len(uvs)).astype(U32), layout_normals=lay_pos.copy(),
                    faces=faces, maximum_influence_per_vertex=self.dims.max_influences, skin_weights=skin,
                    blend_shape_targets=bst)


class _Ball(_HeadShape):
    """An ellipsoid (eyes, teeth)."""

    def __init__(self, center: Sequence[float], radii: Sequence[float]) -> None:
        self.center, self.radii = np.asarray(center, np.float64), np.asarray(radii, np.float64)

    def radial(self, d: np.ndarray) -> np.ndarray:
        return np.ones(d.shape[:-1])


def _sphere_topology(n: int, rng: np.random.Generator) -> tuple:
    """A UV sphere with exactly ``n`` vertices: poles, ``r`` rings of ``s`` vertices and
    ``k < r`` quads split into four triangles around an extra centre vertex.

    Returns unit directions (n, 3), UVs (m, 2) and polygons as ``[tris (T, 3, 2), quads
    (Q, 4, 2)]`` of (position, uv) index pairs."""
    r = max(1, int(math.sqrt((n - 2) / 2)))
    while r > 1 and (n - 2) // r < 3:
        r -= 1
    s = (n - 2) // r
    k = n - 2 - r * s
    theta = math.pi * (np.arange(r) + 1) / (r + 1)
    phi = 2 * math.pi * np.arange(s) / s
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring = np.stack([st * np.sin(phi), np.broadcast_to(ct, (r, s)), st * np.cos(phi)], -1).reshape(-1, 3)
    dirs = np.concatenate([[[0.0, 1.0, 0.0]], ring, [[0.0, -1.0, 0.0]]])
    vid = lambda i, j: 1 + i * s + (j % s)  # noqa: E731
    uid = lambda i, j: i * (s + 1) + j  # noqa: E731
    u = np.arange(s + 1) / s
    v = 1 - (np.arange(r) + 1) / (r + 1)
    uv_grid = np.stack(np.meshgrid(u, v), -1).reshape(-1, 2)
    pole_u = (np.arange(s) + 0.5) / s
    uv_poles = np.concatenate([np.stack([pole_u, np.ones(s)], 1), np.stack([pole_u, np.zeros(s)], 1)])
    uvs = np.concatenate([uv_grid, uv_poles])
    north_uv, south_uv = r * (s + 1), r * (s + 1) + s
    j = np.arange(s)
    south = n - 1 - k
    corner = lambda pos, uv: np.stack([pos, uv], 1)  # noqa: E731
    tris = [np.stack([corner(np.zeros(s, int), north_uv + j), corner(vid(0, j), uid(0, j)),
                      corner(vid(0, j + 1), uid(0, j + 1))], 1),
            np.stack([corner(np.full(s, south), south_uv + j), corner(vid(r - 1, j + 1), uid(r - 1, j + 1)),
                      corner(vid(r - 1, j), uid(r - 1, j))], 1)]
    ii, jj = np.meshgrid(np.arange(r - 1), np.arange(s), indexing="ij")
    ii, jj = ii.reshape(-1), jj.reshape(-1)
    quads = np.stack([np.stack([vid(ii, jj), uid(ii, jj)], 1), np.stack([vid(ii + 1, jj), uid(ii + 1, jj)], 1),
                      np.stack([vid(ii + 1, jj + 1), uid(ii + 1, jj + 1)], 1),
                      np.stack([vid(ii, jj + 1), uid(ii, jj + 1)], 1)], 1)
    if k:
        split = np.sort(rng.choice(len(quads), k, replace=False))
        q = quads[split]
        centers = south + 1 + np.arange(k)
        cdir = dirs[q[:, :, 0]].sum(axis=1)
        cdir /= np.linalg.norm(cdir, axis=1, keepdims=True)
        dirs = np.concatenate([dirs, cdir])
        cuv = len(uvs) + np.arange(k)
        uvs = np.concatenate([uvs, uvs[q[:, :, 1]].mean(axis=1)])
        c = np.stack([centers, cuv], 1)
        fan = [np.stack([q[:, a], q[:, (a + 1) % 4], c], 1) for a in range(4)]
        tris.append(np.concatenate(fan))
        quads = np.delete(quads, split, axis=0)
    polys = [np.ascontiguousarray(np.concatenate(tris)), np.ascontiguousarray(quads)]
    polys = [p for p in polys if len(p)]
    return dirs, uvs, polys


def _skin(pos: np.ndarray, joint_world: np.ndarray, joints: np.ndarray, max_influences: int) -> SkinWeights:
    """Up to ``max_influences`` nearest joints per vertex, weights falling with distance,
    small ones dropped, summing to 1."""
    n, k = len(pos), min(max_influences, len(joints))
    jw = joint_world[joints]
    idx = np.empty((n, k), np.int64)
    dist = np.empty((n, k))
    for a in range(0, n, 4096):
        p = pos[a:a + 4096]
        d2 = (p * p).sum(1)[:, None] + (jw * jw).sum(1)[None, :] - 2 * p @ jw.T
        part = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < len(joints) else np.tile(np.arange(k), (len(p), 1))
        dd = np.take_along_axis(d2, part, 1)
        o = np.argsort(dd, axis=1, kind="stable")
        idx[a:a + 4096] = np.take_along_axis(part, o, 1)
        dist[a:a + 4096] = np.sqrt(np.maximum(np.take_along_axis(dd, o, 1), 0))
    w = 1.0 / (dist + 0.5) ** 3
    w /= w.sum(axis=1, keepdims=True)
    keep = w >= 0.04
    keep[:, 0] = True
    w = np.where(keep, w, 0)
    w /= w.sum(axis=1, keepdims=True)
    counts = keep.sum(axis=1)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return SkinWeights(Ragged(w[keep].astype(F32), offsets), Ragged(joints[idx[keep]].astype(U16), offsets.copy()))


def _pose_targets(n: int, method: int, axis: int, rng: np.random.Generator) -> tuple:
    """``n`` well separated unit quaternions (the first the identity) and their labels.

    Swing solvers get swing-only rotations (axes perpendicular to the twist axis), twist
    solvers rotations about it, the others rotations about directions spread over the
    sphere, at 30, 60 and 90 degrees (slightly jittered)."""
    labels = ["default"]
    rv = [np.zeros(3)]
    k = n - 1
    if method == TWIST:
        mags = [25.0 * (i // 2 + 1) * (1 if i % 2 == 0 else -1) for i in range(k)]
        for a in mags:
            v = np.zeros(3)
            v[axis] = math.radians(a + rng.uniform(-2, 2))
            rv.append(v)
            labels.append(f"twist{'p' if a > 0 else 'n'}{abs(int(a))}")
    elif k:
        mags = (30.0, 60.0, 90.0)
        n_dirs = math.ceil(k / len(mags))
        if method == SWING:
            ang = 2 * math.pi * (np.arange(n_dirs) / n_dirs) + rng.uniform(0, math.pi / 4)
            others = [a for a in range(3) if a != axis]
            dirs = np.zeros((n_dirs, 3))
            dirs[:, others[0]], dirs[:, others[1]] = np.cos(ang), np.sin(ang)
        else:
            dirs = _fibonacci_sphere(n_dirs, rng.uniform(0, 2 * math.pi))
        for i in range(k):
            mag, dv = mags[i // n_dirs], dirs[i % n_dirs]
            rv.append(dv * math.radians(mag + rng.uniform(-2, 2)))
            axes = "".join(f"{'xyz'[a]}{'p' if dv[a] > 0 else 'n'}" for a in range(3) if abs(dv[a]) > 0.35)
            labels.append(f"{axes}{int(mag)}")
    q = _rotvec_to_quat(np.asarray(rv))
    return q, _unique_names(labels)


# ==================================================================================== public API

def synthesize(preset: Union[str, Dimensions], seed: int = 0, geometry: bool = False) -> DNA:
    """A valid synthetic rig with the dimensions of ``preset`` (a name from
    :data:`PRESETS` or a :class:`Dimensions`), deterministic in ``seed``. ``geometry=True``
    adds the meshes (main mesh of each LOD plus the extra meshes, with UVs, normals, skin
    weights and blend shape targets)."""
    dims = preset_dimensions(preset) if isinstance(preset, str) else preset
    if not isinstance(dims, Dimensions):
        raise TypeError(f"preset must be a preset name or Dimensions, got {type(preset).__name__}")
    return _Builder(dims, seed, geometry).build()


def describe(dna: DNA) -> dict:
    """Counts of a rig (what ``dnarig synth`` prints): controls, joints per LOD, joint
    group rows and values, PSD arities, RBF, twist/swing and geometry sizes."""
    dfn, b = dna.definition, dna.behavior
    arity = np.bincount(np.unique(np.asarray(b.psd_rows), return_counts=True)[1]) if len(b.psd_rows) else []
    rbf = dna.rbf
    meshes = dna.geometry.meshes if dna.geometry is not None else []
    return {
        "name": dna.descriptor.name,
        "lods": dna.lod_count,
        "gui_controls": len(dfn.gui_control_names),
        "raw_controls": len(dfn.raw_control_names),
        "psds": int(b.psd_count),
        "psd_arity_histogram": {int(a): int(c) for a, c in enumerate(arity) if c},
        "gui_to_raw_rows": len(b.gui_to_raw.input_indices),
        "joints": len(dfn.joint_names),
        "joints_per_lod": [len(dfn.lod_joint_mapping.for_lod(l)) for l in range(dna.lod_count)],
        "joint_groups": len(b.joint_groups),
        "joint_group_rows": int(sum(len(g.output_indices) for g in b.joint_groups)),
        "joint_group_values": int(sum(np.asarray(g.values).size for g in b.joint_groups)),
        "quaternion_joints": int((np.asarray(dna.joint_behavior_metadata.representations)[:, 1] == 1).sum())
        if dna.joint_behavior_metadata is not None and len(dna.joint_behavior_metadata.representations) else 0,
        "blend_shapes": len(dfn.blend_shape_channel_names),
        "blend_shapes_per_lod": [len(dfn.lod_blend_shape_mapping.for_lod(l)) for l in range(dna.lod_count)],
        "animated_maps": len(dfn.animated_map_names),
        "animated_map_rows_per_lod": [int(x) for x in b.animated_map_lods],
        "ml_controls": dna.ml_control_count,
        "neural_networks": len(dna.ml.neural_networks) if dna.ml is not None else 0,
        "rbf_solvers": len(rbf.solvers) if rbf is not None else 0,
        "rbf_poses": len(rbf.poses) if rbf is not None else 0,
        "rbf_pose_controls": dna.rbf_pose_control_count,
        "rbf_distance_methods": sorted({int(s.distance_method) for s in rbf.solvers}) if rbf is not None else [],
        "twists": len(dna.twist_swing.twists) if dna.twist_swing is not None else 0,
        "swings": len(dna.twist_swing.swings) if dna.twist_swing is not None else 0,
        "meshes": len(dfn.mesh_names),
        "vertices_per_mesh": [len(m.positions) for m in meshes],
        "blend_shape_targets": int(sum(len(m.blend_shape_targets) for m in meshes)),
    }

"""Every count of a synthetic rig, and the presets with the real MetaHuman head's and body's
dimensions."""

from __future__ import annotations

from dataclasses import dataclass


from dnarig.rigs.synth.common import _U16_LIMIT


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

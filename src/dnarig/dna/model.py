"""The DNA data model: one plain dataclass per layer, numpy arrays for every number.

Field declaration order is the binary field order (see ``../shared/spec/dna-format.md`` 5);
each field's metadata names its JSON key, codec and, for layers split over two binary
tags (``desc``+``dsce``, ``mlbh``+``mlbe``, ``rbfb``+``rbfe``), the tag that stores it.

Index arrays are ``uint16`` (``uint32`` for geometry layouts and vertex indices), values
``float32``. Per-joint vectors are ``(n, 3)`` arrays; structure-of-arrays in the file
(``xs``, ``ys``, ``zs``) is a detail of the encoding.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import NamedTuple, Optional

import numpy as np

from dnarig.dna.bulk import MappedFields, make_records, pack_ragged
from dnarig.dna.codecs import (ARR_F32, ARR_U16, ARR_U32, F32, I32, STR, STR_LIST, U8, U16, U16_MATRIX, U32,
                     Columns, Cursor, ListOf, Ragged, RaggedList, Record, StrPair, StructArray, Tuple, Wrapped, spec)

VEC3 = Columns(("xs", "ys", "zs"))
UV = Columns(("us", "vs"))


class FileVersion(NamedTuple):
    """A DNA file format version, e.g. ``FileVersion(2, 8)`` (printed ``2.8``)."""

    generation: int
    version: int

    def __str__(self) -> str:
        return f"{self.generation}.{self.version}"

    @property
    def layout(self) -> int:
        """Which version's field lists apply: 1..8, or 8 for any other (newer) pair."""
        return self.version if self.generation == 2 and 1 <= self.version <= 8 else 8

    @classmethod
    def parse(cls, text: "str | tuple | FileVersion") -> "FileVersion":
        if isinstance(text, tuple):
            return cls(int(text[0]), int(text[1]))
        try:
            g, v = str(text).split(".")
            return cls(int(g), int(v))
        except ValueError:
            raise ValueError(f"expected a version like '2.8', got {text!r}") from None


LATEST = FileVersion(2, 8)


@dataclass(eq=False)
class LODMapping:
    """Which elements each LOD uses: LOD ``l`` uses ``indices[lods[l]]``."""

    lods: np.ndarray = spec("lods", ARR_U16)
    indices: list = spec("indices", U16_MATRIX)

    def for_lod(self, lod: int) -> np.ndarray:
        if lod >= len(self.lods) or self.lods[lod] >= len(self.indices):
            return np.zeros(0, np.uint16)
        return self.indices[self.lods[lod]]

    @classmethod
    def from_lists(cls, lists: list) -> "LODMapping":
        """One list per LOD (no sharing)."""
        return cls(np.arange(len(lists), dtype=np.uint16), [np.asarray(x, np.uint16) for x in lists])


LOD_MAPPING = Record(LODMapping)


@dataclass(eq=False)
class ConditionalTable:
    """Piecewise-linear mapping rows: ``out[o] += slope * in[i] + cut`` when ``from <= in <= to``."""

    input_indices: np.ndarray = spec("inputIndices", ARR_U16)
    output_indices: np.ndarray = spec("outputIndices", ARR_U16)
    from_values: np.ndarray = spec("fromValues", ARR_F32)
    to_values: np.ndarray = spec("toValues", ARR_F32)
    slope_values: np.ndarray = spec("slopeValues", ARR_F32)
    cut_values: np.ndarray = spec("cutValues", ARR_F32)


CONDITIONAL_TABLE = Record(ConditionalTable)


# ---------------------------------------------------------------------------------- descriptor

@dataclass(eq=False)
class Descriptor:
    """Who the rig is and how its numbers are to be read (units, axes, rotation order)."""

    name: str = spec("name", STR)
    archetype: int = spec("archetype", U16)
    gender: int = spec("gender", U16)
    age: int = spec("age", U16)
    metadata: list = spec("metadata", ListOf(StrPair()))
    translation_unit: int = spec("translationUnit", U16)
    rotation_unit: int = spec("rotationUnit", U16)
    coordinate_system: tuple = spec("coordinateSystem", Tuple(("xAxis", "yAxis", "zAxis"), U16, (1, 2, 4)))
    lod_count: int = spec("lodCount", U16)
    db_max_lod: int = spec("maxLOD", U16)
    db_complexity: str = spec("complexity", STR)
    db_name: str = spec("dbName", STR)
    # stored in the ``dsce`` layer (2.7+); these defaults apply to files without it
    rotation_sequence: int = spec("rotationSequence", Wrapped(U32), layer="dsce", default=0)
    rotation_sign: tuple = spec("rotationSign", Tuple(("x", "y", "z"), I32, (1, 1, 1)), layer="dsce")
    face_winding_order: int = spec("faceWindingOrder", Wrapped(U8), layer="dsce", since=8, default=0)


# ---------------------------------------------------------------------------------- definition

@dataclass(eq=False)
class Definition:
    """Names of everything, the joint hierarchy and neutral pose, and what each LOD uses."""

    lod_joint_mapping: LODMapping = spec("lodJointMapping", LOD_MAPPING)
    lod_blend_shape_mapping: LODMapping = spec("lodBlendShapeMapping", LOD_MAPPING)
    lod_animated_map_mapping: LODMapping = spec("lodAnimatedMapMapping", LOD_MAPPING)
    lod_mesh_mapping: LODMapping = spec("lodMeshMapping", LOD_MAPPING)
    gui_control_names: list = spec("guiControlNames", STR_LIST)
    raw_control_names: list = spec("rawControlNames", STR_LIST)
    joint_names: list = spec("jointNames", STR_LIST)
    blend_shape_channel_names: list = spec("blendShapeChannelNames", STR_LIST)
    animated_map_names: list = spec("animatedMapNames", STR_LIST)
    mesh_names: list = spec("meshNames", STR_LIST)
    mesh_blend_shape_mesh_indices: np.ndarray = spec("from", ARR_U16, group=("meshBlendShapeChannelMapping",))
    mesh_blend_shape_channel_indices: np.ndarray = spec("to", ARR_U16, group=("meshBlendShapeChannelMapping",))
    joint_hierarchy: np.ndarray = spec("jointHierarchy", ARR_U16)
    neutral_joint_translations: np.ndarray = spec("neutralJointTranslations", VEC3)
    neutral_joint_rotations: np.ndarray = spec("neutralJointRotations", VEC3)


# ---------------------------------------------------------------------------------- behavior

@dataclass(eq=False)
class JointGroup(MappedFields):
    """A dense block of the joint matrix: ``values`` is row-major ``(len(output_indices),
    len(input_indices))``; LOD ``l`` uses its first ``lods[l]`` rows.

    Read from a file, ``values`` of a large joint matrix stays in the file's bytes until it is
    first used (:class:`~dnarig.dna.bulk.MappedFields`; a rig compiles straight from them)."""

    _mapped_fields = ("values",)

    lods: np.ndarray = spec("lods", ARR_U16)
    input_indices: np.ndarray = spec("inputIndices", ARR_U16)
    output_indices: np.ndarray = spec("outputIndices", ARR_U16)
    values: np.ndarray = spec("values", ARR_F32)
    joint_indices: np.ndarray = spec("jointIndices", ARR_U16)

    @property
    def matrix(self) -> np.ndarray:
        """``values`` as a ``(rows, columns)`` view."""
        return self.values.reshape(len(self.output_indices), len(self.input_indices))


_CONTROLS, _JOINTS, _BLEND, _MAPS = ("controls",), ("joints",), ("blendShapeChannels",), ("animatedMaps",)
#: the four parts of the behavior layer (2.1 stores each at its own section offset)
BEHAVIOR_PARTS = (_CONTROLS, _JOINTS, _BLEND, _MAPS)


@dataclass(eq=False)
class Behavior:
    """The rig's dynamics: GUI->raw table, PSD correctives, joint groups, blend shape and
    animated map tables."""

    psd_count: int = spec("psdCount", U16, group=_CONTROLS)
    gui_to_raw: ConditionalTable = spec("conditionals", CONDITIONAL_TABLE, group=_CONTROLS)
    psd_rows: np.ndarray = spec("rows", ARR_U16, group=_CONTROLS + ("psds",))
    psd_columns: np.ndarray = spec("columns", ARR_U16, group=_CONTROLS + ("psds",))
    psd_values: np.ndarray = spec("values", ARR_F32, group=_CONTROLS + ("psds",))
    joint_row_count: int = spec("rowCount", U16, group=_JOINTS)
    joint_column_count: int = spec("colCount", U16, group=_JOINTS)
    joint_groups: list = spec("jointGroups", ListOf(Record(JointGroup)), group=_JOINTS)
    blend_shape_lods: np.ndarray = spec("lods", ARR_U16, group=_BLEND)
    blend_shape_input_indices: np.ndarray = spec("inputIndices", ARR_U16, group=_BLEND)
    blend_shape_output_indices: np.ndarray = spec("outputIndices", ARR_U16, group=_BLEND)
    animated_map_lods: np.ndarray = spec("lods", ARR_U16, group=_MAPS)
    animated_maps: ConditionalTable = spec("conditionals", CONDITIONAL_TABLE, group=_MAPS)


# ---------------------------------------------------------------------------------- geometry

@dataclass(eq=False)
class SkinWeights:
    """Per-vertex influences: vertex ``v`` has ``weights[v]`` on joints ``joint_indices[v]``."""

    weights: Ragged = field(default_factory=lambda: Ragged.empty(np.float32))
    joint_indices: Ragged = field(default_factory=lambda: Ragged.empty(np.uint16))

    def __len__(self) -> int:
        return len(self.weights)


@dataclass(eq=False)
class BlendShapeTarget:
    """Sparse vertex deltas of one blend shape channel on one mesh."""

    deltas: np.ndarray = spec("deltas", VEC3)
    vertex_indices: np.ndarray = spec("vertexIndices", ARR_U32)
    blend_shape_channel_index: int = spec("blendShapeChannelIndex", U16)


class PendingTargets:
    """A mesh's blend shape targets as read: every delta ``(D, 3)`` float32, vertex index
    ``(V,)`` uint32 and channel ``(T,)`` uint16 in one array each, with the per-target counts.
    :class:`Mesh` turns it into its ``BlendShapeTarget`` list the first time
    ``blend_shape_targets`` is used; each target then holds (writable, disjoint) views of
    these arrays."""

    __slots__ = ("deltas", "vertices", "channels", "delta_counts", "vertex_counts")

    def __init__(self, deltas: np.ndarray, vertices: np.ndarray, channels: np.ndarray,
                 delta_counts: np.ndarray, vertex_counts: np.ndarray) -> None:
        self.deltas, self.vertices, self.channels = deltas, vertices, channels
        self.delta_counts, self.vertex_counts = delta_counts, vertex_counts

    def __len__(self) -> int:
        return len(self.channels)

    def targets(self) -> list:
        d_off = np.concatenate(([0], np.cumsum(self.delta_counts))).tolist()
        v_off = np.concatenate(([0], np.cumsum(self.vertex_counts))).tolist()
        deltas, vertices, n = self.deltas, self.vertices, len(self.channels)
        return make_records(BlendShapeTarget, ("deltas", "vertex_indices", "blend_shape_channel_index"),
                            ([deltas[d_off[t]:d_off[t + 1]] for t in range(n)],
                             [vertices[v_off[t]:v_off[t + 1]] for t in range(n)], self.channels.tolist()))


class _TargetList(ListOf):
    """``BlendShapeTarget[]`` in one compiled pass each way. Reading walks every target's
    counts and decodes all deltas, vertex indices and channels at once
    (:func:`dnarig.dna.codec_kernels.read_targets`; a
    :class:`PendingTargets`, which the mesh turns into targets when they are first used);
    writing encodes all targets into one buffer. Malformed data is left to the generic
    reader, which names the exact field."""

    #: written: deltas xs, ys, zs (f32) and vertexIndices (u32), then a u16 channel index per target
    _TAIL, _F4, _U4 = 2, np.dtype(">f4"), np.dtype(">u4")

    def __init__(self) -> None:
        super().__init__(Record(BlendShapeTarget))

    def read(self, cur: Cursor) -> list:
        from dnarig.dna.codec_kernels import read_targets
        start = cur.pos
        n = cur.count(self.elem.min_size)
        deltas, vertices, channels, k, m, pos, ok = read_targets(np.frombuffer(cur.buf, np.uint8), cur.pos,
                                                                 cur.end, n)
        if not ok:
            cur.pos = start
            return super().read(cur)
        cur.pos = pos
        return PendingTargets(deltas, vertices, channels, k, m)

    def write(self, out: bytearray, value: list) -> None:
        channels = np.array([int(t.blend_shape_channel_index) for t in value], np.int64)
        if not len(value) or channels.min() < 0 or channels.max() > 0xFFFF:
            super().write(out, value)  # nothing to pack, or a channel the generic writer rejects
            return
        # each array converted as its own codec writes it (concatenate casts them one by one)
        deltas = [np.asarray(t.deltas).reshape(-1, 3) for t in value]
        vertices = [np.asarray(t.vertex_indices).reshape(-1) for t in value]
        k = [len(a) for a in deltas]
        xyz = np.concatenate([a.T for a in deltas], axis=1, out=np.empty((3, sum(k)), self._F4), casting="unsafe")
        blob, tail = pack_ragged([k, k, k, [len(v) for v in vertices]],
                                 [*xyz, np.concatenate(vertices, dtype=self._U4, casting="unsafe")], self._TAIL)
        blob[tail] = channels >> 8
        blob[tail + 1] = channels & 0xFF
        out += struct.pack(">I", len(value))
        out += memoryview(blob)


_LAYOUTS = ("layouts",)


@dataclass(eq=False)
class Mesh:
    """One mesh: OBJ-like positions/UVs/normals, face-vertex layouts, polygons, skinning and
    blend shape targets."""

    positions: np.ndarray = spec("positions", VEC3)
    texture_coordinates: np.ndarray = spec("textureCoordinates", UV)
    normals: np.ndarray = spec("normals", VEC3)
    layout_positions: np.ndarray = spec("positions", ARR_U32, group=_LAYOUTS)
    layout_texture_coordinates: np.ndarray = spec("textureCoordinates", ARR_U32, group=_LAYOUTS)
    layout_normals: np.ndarray = spec("normals", ARR_U32, group=_LAYOUTS)
    faces: Ragged = spec("faces", RaggedList([("layoutIndices", "u4")], lambda r: r, lambda r: (r,)))
    maximum_influence_per_vertex: int = spec("maximumInfluencePerVertex", U16)
    skin_weights: SkinWeights = spec("skinWeights", RaggedList([("weights", "f4"), ("jointIndices", "u2")],
                                                               SkinWeights, lambda s: (s.weights, s.joint_indices)))
    blend_shape_targets: list = spec("blendShapeTargets", _TargetList(), skip="blend_shapes")

    # A read mesh keeps its targets as one :class:`PendingTargets` until ``blend_shape_targets``
    # is first used: then (and only then) the list of ``BlendShapeTarget`` objects is made and
    # stored like any other attribute. Assigning the attribute replaces any pending targets.
    def __setattr__(self, name: str, value: object) -> None:
        if name == "blend_shape_targets":
            held = self.__dict__
            held.pop("_pending_targets", None)
            if isinstance(value, PendingTargets):
                held.pop(name, None)
                held["_pending_targets"] = value
                return
        object.__setattr__(self, name, value)

    def __getattr__(self, name: str) -> object:  # called only for attributes not set
        if name == "blend_shape_targets":
            pending = self.__dict__.get("_pending_targets")
            if pending is not None:
                self.blend_shape_targets = targets = pending.targets()
                return targets
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


MESH = Record(Mesh, sized=True, end_offset_in_v21=True)


@dataclass(eq=False)
class Geometry:
    meshes: list = spec("meshes", ListOf(MESH))


# ---------------------------------------------------------------------------------- machine learning

@dataclass(eq=False)
class NeuralNetworkLayer:
    """A dense layer ``act(weights @ x + biases)``; ``weights`` is row-major (outputs, inputs)."""

    biases: np.ndarray = spec("biases", ARR_F32)
    weights: np.ndarray = spec("weights", ARR_F32)
    activation_function: int = spec("functionId", U16, group=("activationFunction",))
    activation_parameters: np.ndarray = spec("parameters", ARR_F32, group=("activationFunction",))


@dataclass(eq=False)
class NeuralNetwork:
    output_indices: np.ndarray = spec("outputIndices", ARR_U16)
    input_indices: np.ndarray = spec("inputIndices", ARR_U16)
    layers: list = spec("layers", ListOf(Record(NeuralNetworkLayer)))


@dataclass(eq=False)
class MLOperation:
    parameters: np.ndarray = spec("parameters", ARR_U32)
    dependency_set_indices: np.ndarray = spec("mlOperationSetDependencyIndices", ARR_U16)
    dependency_operation_indices: np.ndarray = spec("mlOperationDependencyIndices", ARR_U16)
    operation_type: int = spec("operationType", U16)


@dataclass(eq=False)
class MLTypeData:
    """One ML model type: operation sets, each with its own LOD mapping."""

    lod_operation_mappings: list = spec("lodMLOperationMappings", ListOf(LOD_MAPPING))
    operations: list = spec("operations", ListOf(ListOf(Record(MLOperation))))


_REGIONS, _MLJ = ("neuralNetworkToMeshRegion",), ("mlbJoints",)


@dataclass(eq=False)
class MachineLearnedBehavior:
    """ML controls and neural networks (``mlbh``) and the generalised operation graph with
    ML-driven joints (``mlbe``, 2.6+)."""

    control_names: list = spec("mlControlNames", STR_LIST)
    lod_neural_network_mapping: LODMapping = spec("lodNeuralNetworkMapping", LOD_MAPPING)
    mesh_region_names: list = spec("regionNames", ListOf(STR_LIST), group=_REGIONS)
    mesh_region_network_indices: list = spec("indices", ListOf(U16_MATRIX), group=_REGIONS)
    neural_networks: list = spec("neuralNetworks", ListOf(Record(NeuralNetwork, sized=True)))
    type_data: list = spec("mlbTypeData", ListOf(Record(MLTypeData)), layer="mlbe")
    joint_parameter_keys: np.ndarray = spec("parameterKeys", ARR_U16, group=_MLJ, layer="mlbe")
    joint_parameter_values: np.ndarray = spec("parameterValues", ARR_U16, group=_MLJ, layer="mlbe")
    joint_input_indices: np.ndarray = spec("inputIndices", ARR_U16, group=_MLJ, layer="mlbe")
    joint_output_indices: np.ndarray = spec("outputIndices", ARR_U16, group=_MLJ, layer="mlbe")


# ---------------------------------------------------------------------------------- RBF

@dataclass(eq=False)
class RBFSolver:
    name: str = spec("name", STR)
    raw_control_indices: np.ndarray = spec("rawControlIndices", ARR_U16)
    pose_indices: np.ndarray = spec("poseIndices", ARR_U16)
    raw_control_values: np.ndarray = spec("rawControlValues", ARR_F32)
    radius: float = spec("radius", F32)
    weight_threshold: float = spec("weightThreshold", F32)
    solver_type: int = spec("solverType", U16)
    automatic_radius: int = spec("automaticRadius", U16)
    distance_method: int = spec("distanceMethod", U16)
    normalize_method: int = spec("normalizeMethod", U16)
    function_type: int = spec("functionType", U16)
    twist_axis: int = spec("twistAxis", U16)

    @property
    def targets(self) -> np.ndarray:
        """``raw_control_values`` as ``(poses, inputs)``."""
        return self.raw_control_values.reshape(len(self.pose_indices), len(self.raw_control_indices))


@dataclass(eq=False)
class RBFPose:
    name: str = spec("name", STR)
    scale: float = spec("scale", F32, default=1.0)


@dataclass(eq=False)
class RBFPoseControls:
    """What one pose reads (product of inputs) and writes (weighted outputs)."""

    input_control_indices: np.ndarray = spec("inputControlIndices", ARR_U16)
    output_control_indices: np.ndarray = spec("outputControlIndices", ARR_U16)
    output_control_weights: np.ndarray = spec("outputControlWeights", ARR_F32)


@dataclass(eq=False)
class RBFBehavior:
    """RBF solvers and poses (``rbfb``) with pose controls (``rbfe``, 2.5+)."""

    lod_solver_mapping: LODMapping = spec("lodSolverMapping", LOD_MAPPING)
    solvers: list = spec("solvers", ListOf(Record(RBFSolver, sized=True)))
    poses: list = spec("poses", ListOf(Record(RBFPose)))
    pose_control_names: list = spec("poseControlNames", STR_LIST, layer="rbfe")
    pose_controls: list = spec("poses", ListOf(Record(RBFPoseControls)), layer="rbfe")


# ---------------------------------------------------------------------------------- joints metadata

@dataclass(eq=False)
class JointBehaviorMetadata:
    """Per joint (translation, rotation, scale) representation; rotation 1 = quaternion."""

    representations: np.ndarray = spec("jointRepresentations", StructArray(("translation", "rotation", "scale")))

    def rotation_representation(self, joint_count: int) -> np.ndarray:
        """Rotation representation of every joint (missing entries are Euler, 0)."""
        out = np.zeros(joint_count, np.uint16)
        n = min(joint_count, len(self.representations))
        out[:n] = self.representations[:n, 1]
        return out


@dataclass(eq=False)
class TwistSwingSetup:
    """Output joints whose rotation is the twist (or swing) part of one input quaternion."""

    blend_weights: np.ndarray = spec("BlendWeights", ARR_F32)
    output_joint_indices: np.ndarray = spec("OutputJointIndices", ARR_U16)
    input_control_indices: np.ndarray = spec("InputControlIndices", ARR_U16)
    twist_axis: int = spec("twistAxis", U16)


def _prefixed(prefix: str) -> Record:
    return Record(TwistSwingSetup, rename={k: prefix + k for k in ("BlendWeights", "OutputJointIndices",
                                                                  "InputControlIndices")})


@dataclass(eq=False)
class TwistSwingBehavior:
    twists: list = spec("twists", ListOf(_prefixed("twist")))
    swings: list = spec("swings", ListOf(_prefixed("swing")))


# ---------------------------------------------------------------------------------- the DNA

@dataclass(eq=False)
class LayerEntry:
    """One entry of the layer index table. ``blob`` holds an unknown layer's bytes verbatim."""

    id: int
    layer_version: int
    blob: Optional[bytes] = None
    offset: Optional[int] = None  # where the layer was found in the file it was read from
    size: Optional[int] = None  # its byte length there

    @property
    def tag(self) -> str:
        return self.id.to_bytes(4, "big").decode("latin-1")

    @property
    def key(self) -> str:
        """The JSON member name, e.g. ``desc1.1``."""
        return f"{self.tag}{self.layer_version >> 16}.{self.layer_version & 0xFFFF}"


@dataclass(eq=False)
class DNA:
    """A whole DNA file. Each layer attribute is ``None`` when absent or not loaded."""

    version: FileVersion = LATEST
    descriptor: Optional[Descriptor] = field(default_factory=Descriptor)
    definition: Optional[Definition] = None
    behavior: Optional[Behavior] = None
    geometry: Optional[Geometry] = None
    ml: Optional[MachineLearnedBehavior] = None
    rbf: Optional[RBFBehavior] = None
    twist_swing: Optional[TwistSwingBehavior] = None
    joint_behavior_metadata: Optional[JointBehaviorMetadata] = None
    #: the layer index as read (2.2+); empty for new DNA or one read from 2.1
    layers: list = field(default_factory=list)

    @property
    def unknown_layers(self) -> list:
        return [e for e in self.layers if e.blob is not None]

    @property
    def lod_count(self) -> int:
        return self.descriptor.lod_count if self.descriptor else 0

    # Counts of the control vector ``[raw | psd | ml | rbf pose controls]``.
    @property
    def raw_control_count(self) -> int:
        return len(self.definition.raw_control_names) if self.definition else 0

    @property
    def psd_count(self) -> int:
        return self.behavior.psd_count if self.behavior else 0

    @property
    def ml_control_count(self) -> int:
        return len(self.ml.control_names) if self.ml else 0

    @property
    def rbf_pose_control_count(self) -> int:
        return len(self.rbf.pose_control_names) if self.rbf else 0

    def copy(self) -> "DNA":
        """A deep copy (arrays included), e.g. to edit or filter without touching the original."""
        import copy
        return copy.deepcopy(self)

    def __repr__(self) -> str:
        present = [n for n in LAYER_ATTRIBUTES if getattr(self, n) is not None]
        name = self.descriptor.name if self.descriptor else "?"
        return f"<DNA {name!r} v{self.version} lods={self.lod_count} layers={present}>"


#: the DNA attributes that hold layers, in the order the API lists them
LAYER_ATTRIBUTES = ("descriptor", "definition", "behavior", "geometry", "ml", "rbf", "twist_swing",
                    "joint_behavior_metadata")

"""What the reference reader's getters would return for a :class:`dnarig.DNA`, in the shape
of the golden ``<rig>.content*.json`` files (conformance README, "key naming"), and a
comparison that names the JSON-pointer paths where two such structures differ.

Conventions: a getter with index arguments becomes a list over every valid index, nested in
argument order; enums are ints; floats are Python floats holding float32 values; per-mesh
getters run over the definition's mesh count and per-joint JBMD getters over its joint count
(layers that were not loaded answer with zeros and empty lists, as the reference does).
"""

from __future__ import annotations

import gzip
import json
import math
import os
from pathlib import Path
from typing import Any, Iterator, Optional

import numpy as np

from dnarig.dna import derived
from dnarig.dna.model import DNA

__all__ = ["reference_view", "diff_paths", "load_json", "corpus_dir"]


def corpus_dir() -> Path:
    """The conformance corpus: ``$DNARIG_CONFORMANCE``, else the copy in ``tests/data/conformance``."""
    env = os.environ.get("DNARIG_CONFORMANCE")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1] / "data" / "conformance"


def load_json(path: str) -> Any:
    """A golden JSON file, gzip-compressed or not."""
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "rt", encoding="utf-8") as fh:
        return json.load(fh)


# ------------------------------------------------------------------------------ conversions

def _ints(a: Any) -> list:
    return np.asarray(a).astype(np.int64).tolist()


def _floats(a: Any) -> list:
    return np.asarray(a, np.float32).astype(np.float64).tolist()


def _f(x: Any) -> float:
    return float(np.float32(x))


def _vec3(a: Any) -> list:
    """An ``(n, 3)`` array as ``[[x, y, z], ...]``."""
    return np.asarray(a, np.float32).reshape(-1, 3).astype(np.float64).tolist()


def _col(a: Any, k: int, width: int) -> list:
    return _floats(np.asarray(a, np.float32).reshape(-1, width)[:, k])


def _lod_lists(mapping, lod_count: int) -> list:
    return [_ints(x) for x in derived.lod_indices(mapping, lod_count)]


# ------------------------------------------------------------------------------ layers

def _descriptor(dna: DNA) -> dict:
    d = dna.descriptor
    keys = [k for k, _ in d.metadata]
    first = {}
    for k, v in d.metadata:
        first.setdefault(k, v)
    cs, sign = d.coordinate_system, d.rotation_sign
    return {
        "getName": d.name, "getArchetype": int(d.archetype), "getGender": int(d.gender), "getAge": int(d.age),
        "getMetaDataCount": len(d.metadata), "getMetaDataKey": keys,
        "getMetaDataValue": [first[k] for k in keys],
        "getTranslationUnit": int(d.translation_unit), "getRotationUnit": int(d.rotation_unit),
        "getCoordinateSystem": {"x": int(cs[0]), "y": int(cs[1]), "z": int(cs[2])},
        "getRotationSequence": int(d.rotation_sequence),
        "getRotationSign": {"x": int(sign[0]), "y": int(sign[1]), "z": int(sign[2])},
        "getFaceWindingOrder": int(d.face_winding_order),
        "getLODCount": int(d.lod_count), "getDBMaxLOD": int(d.db_max_lod),
        "getDBComplexity": d.db_complexity, "getDBName": d.db_name,
    }


def _definition(dna: DNA) -> dict:
    from dnarig.dna.model import Definition
    d = dna.definition if dna.definition is not None else Definition()
    lods = dna.lod_count
    mesh_from, mesh_to = _ints(d.mesh_blend_shape_mesh_indices), _ints(d.mesh_blend_shape_channel_indices)
    t = np.asarray(d.neutral_joint_translations, np.float32).reshape(-1, 3)
    r = np.asarray(d.neutral_joint_rotations, np.float32).reshape(-1, 3)
    return {
        "getGUIControlCount": len(d.gui_control_names), "getGUIControlName": list(d.gui_control_names),
        "getRawControlCount": len(d.raw_control_names), "getRawControlName": list(d.raw_control_names),
        "getJointCount": len(d.joint_names), "getJointName": list(d.joint_names),
        "getJointParentIndex": _ints(d.joint_hierarchy),
        "getJointIndexListCount": len(d.lod_joint_mapping.indices),
        "getJointIndicesForLOD": _lod_lists(d.lod_joint_mapping, lods),
        "getBlendShapeChannelCount": len(d.blend_shape_channel_names),
        "getBlendShapeChannelName": list(d.blend_shape_channel_names),
        "getBlendShapeChannelIndexListCount": len(d.lod_blend_shape_mapping.indices),
        "getBlendShapeChannelIndicesForLOD": _lod_lists(d.lod_blend_shape_mapping, lods),
        "getAnimatedMapCount": len(d.animated_map_names), "getAnimatedMapName": list(d.animated_map_names),
        "getAnimatedMapIndexListCount": len(d.lod_animated_map_mapping.indices),
        "getAnimatedMapIndicesForLOD": _lod_lists(d.lod_animated_map_mapping, lods),
        "getMeshCount": len(d.mesh_names), "getMeshName": list(d.mesh_names),
        "getMeshIndexListCount": len(d.lod_mesh_mapping.indices),
        "getMeshIndicesForLOD": _lod_lists(d.lod_mesh_mapping, lods),
        "getMeshBlendShapeChannelMappingCount": len(mesh_from),
        "getMeshBlendShapeChannelMapping": [{"meshIndex": m, "blendShapeChannelIndex": c}
                                            for m, c in zip(mesh_from, mesh_to)],
        "getMeshBlendShapeChannelMappingIndicesForLOD":
            [_ints(x) for x in derived.mesh_blend_shape_mapping_indices(dna)],
        "getNeutralJointTranslation": _vec3(t),
        "getNeutralJointTranslationXs": _floats(t[:, 0]), "getNeutralJointTranslationYs": _floats(t[:, 1]),
        "getNeutralJointTranslationZs": _floats(t[:, 2]),
        "getNeutralJointRotation": _vec3(r),
        "getNeutralJointRotationXs": _floats(r[:, 0]), "getNeutralJointRotationYs": _floats(r[:, 1]),
        "getNeutralJointRotationZs": _floats(r[:, 2]),
    }


def _behavior(dna: DNA) -> dict:
    from dnarig.dna.model import Behavior
    b = dna.behavior if dna.behavior is not None else Behavior()
    g2r, am = b.gui_to_raw, b.animated_maps
    groups = b.joint_groups
    return {
        "getGUIToRawInputIndices": _ints(g2r.input_indices), "getGUIToRawOutputIndices": _ints(g2r.output_indices),
        "getGUIToRawFromValues": _floats(g2r.from_values), "getGUIToRawToValues": _floats(g2r.to_values),
        "getGUIToRawSlopeValues": _floats(g2r.slope_values), "getGUIToRawCutValues": _floats(g2r.cut_values),
        "getPSDCount": int(b.psd_count), "getPSDRowIndices": _ints(b.psd_rows),
        "getPSDColumnIndices": _ints(b.psd_columns), "getPSDValues": _floats(b.psd_values),
        "getJointRowCount": int(b.joint_row_count), "getJointColumnCount": int(b.joint_column_count),
        "getJointVariableAttributeIndices": [_ints(x) for x in derived.joint_variable_attribute_indices(dna)],
        "getJointGroupCount": len(groups),
        "getJointGroupLODs": [_ints(g.lods) for g in groups],
        "getJointGroupInputIndices": [_ints(g.input_indices) for g in groups],
        "getJointGroupOutputIndices": [_ints(g.output_indices) for g in groups],
        "getJointGroupValues": [_floats(g.values) for g in groups],
        "getJointGroupJointIndices": [_ints(g.joint_indices) for g in groups],
        "getBlendShapeChannelLODs": _ints(b.blend_shape_lods),
        "getBlendShapeChannelInputIndices": _ints(b.blend_shape_input_indices),
        "getBlendShapeChannelOutputIndices": _ints(b.blend_shape_output_indices),
        "getAnimatedMapLODs": _ints(b.animated_map_lods),
        "getAnimatedMapInputIndices": _ints(am.input_indices), "getAnimatedMapOutputIndices": _ints(am.output_indices),
        "getAnimatedMapFromValues": _floats(am.from_values), "getAnimatedMapToValues": _floats(am.to_values),
        "getAnimatedMapSlopeValues": _floats(am.slope_values), "getAnimatedMapCutValues": _floats(am.cut_values),
    }


_GEOMETRY_KEYS = (
    "getVertexPositionCount", "getVertexPosition", "getVertexPositionXs", "getVertexPositionYs",
    "getVertexPositionZs", "getVertexTextureCoordinateCount", "getVertexTextureCoordinate",
    "getVertexTextureCoordinateUs", "getVertexTextureCoordinateVs", "getVertexNormalCount", "getVertexNormal",
    "getVertexNormalXs", "getVertexNormalYs", "getVertexNormalZs", "getVertexLayoutCount", "getVertexLayout",
    "getVertexLayoutPositionIndices", "getVertexLayoutTextureCoordinateIndices", "getVertexLayoutNormalIndices",
    "getFaceCount", "getFaceVertexLayoutIndices", "getMaximumInfluencePerVertex", "getSkinWeightsCount",
    "getSkinWeightsValues", "getSkinWeightsJointIndices", "getBlendShapeTargetCount", "getBlendShapeChannelIndex",
    "getBlendShapeTargetDeltaCount", "getBlendShapeTargetDelta", "getBlendShapeTargetDeltaXs",
    "getBlendShapeTargetDeltaYs", "getBlendShapeTargetDeltaZs", "getBlendShapeTargetVertexIndices",
)


def _mesh(mesh) -> dict:
    p = np.asarray(mesh.positions, np.float32).reshape(-1, 3)
    uv = np.asarray(mesh.texture_coordinates, np.float32).reshape(-1, 2)
    n = np.asarray(mesh.normals, np.float32).reshape(-1, 3)
    lp, lt, ln = (_ints(mesh.layout_positions), _ints(mesh.layout_texture_coordinates), _ints(mesh.layout_normals))
    sw = mesh.skin_weights
    targets = mesh.blend_shape_targets
    deltas = [np.asarray(t.deltas, np.float32).reshape(-1, 3) for t in targets]
    return {
        "getVertexPositionCount": len(p), "getVertexPosition": _vec3(p),
        "getVertexPositionXs": _floats(p[:, 0]), "getVertexPositionYs": _floats(p[:, 1]),
        "getVertexPositionZs": _floats(p[:, 2]),
        "getVertexTextureCoordinateCount": len(uv), "getVertexTextureCoordinate": uv.astype(np.float64).tolist(),
        "getVertexTextureCoordinateUs": _floats(uv[:, 0]), "getVertexTextureCoordinateVs": _floats(uv[:, 1]),
        "getVertexNormalCount": len(n), "getVertexNormal": _vec3(n),
        "getVertexNormalXs": _floats(n[:, 0]), "getVertexNormalYs": _floats(n[:, 1]),
        "getVertexNormalZs": _floats(n[:, 2]),
        "getVertexLayoutCount": len(lp), "getVertexLayout": [list(x) for x in zip(lp, lt, ln)],
        "getVertexLayoutPositionIndices": lp, "getVertexLayoutTextureCoordinateIndices": lt,
        "getVertexLayoutNormalIndices": ln,
        "getFaceCount": len(mesh.faces), "getFaceVertexLayoutIndices": _ragged(mesh.faces, _ints),
        "getMaximumInfluencePerVertex": int(mesh.maximum_influence_per_vertex),
        "getSkinWeightsCount": len(sw), "getSkinWeightsValues": _ragged(sw.weights, _floats),
        "getSkinWeightsJointIndices": _ragged(sw.joint_indices, _ints),
        "getBlendShapeTargetCount": len(targets),
        "getBlendShapeChannelIndex": [int(t.blend_shape_channel_index) for t in targets],
        "getBlendShapeTargetDeltaCount": [len(x) for x in deltas],
        "getBlendShapeTargetDelta": [_vec3(x) for x in deltas],
        "getBlendShapeTargetDeltaXs": [_floats(x[:, 0]) for x in deltas],
        "getBlendShapeTargetDeltaYs": [_floats(x[:, 1]) for x in deltas],
        "getBlendShapeTargetDeltaZs": [_floats(x[:, 2]) for x in deltas],
        "getBlendShapeTargetVertexIndices": [_ints(t.vertex_indices) for t in targets],
    }


def _ragged(r, convert) -> list:
    """A :class:`~dnarig.dna.codecs.Ragged` as a list of lists, converted in one go."""
    flat = convert(r.values)
    offsets = np.asarray(r.offsets).tolist()
    return [flat[offsets[i]:offsets[i + 1]] for i in range(len(offsets) - 1)]


_EMPTY_MESH = {k: ([] if k not in ("getVertexPositionCount", "getVertexTextureCoordinateCount",
                                   "getVertexNormalCount", "getVertexLayoutCount", "getFaceCount",
                                   "getMaximumInfluencePerVertex", "getSkinWeightsCount",
                                   "getBlendShapeTargetCount") else 0)
               for k in _GEOMETRY_KEYS}


def _geometry(dna: DNA) -> dict:
    mesh_count = len(dna.definition.mesh_names) if dna.definition is not None else 0
    meshes = dna.geometry.meshes if dna.geometry is not None else []
    per_mesh = [_mesh(meshes[i]) if i < len(meshes) else _EMPTY_MESH for i in range(mesh_count)]
    return {k: [m[k] for m in per_mesh] for k in _GEOMETRY_KEYS}


def _ml(dna: DNA) -> dict:
    from dnarig.dna.model import MachineLearnedBehavior
    ml = dna.ml if dna.ml is not None else MachineLearnedBehavior()
    mesh_count = len(dna.definition.mesh_names) if dna.definition is not None else 0
    names, indices = ml.mesh_region_names, ml.mesh_region_network_indices
    nets = ml.neural_networks
    return {
        "getMLControlCount": len(ml.control_names), "getMLControlName": list(ml.control_names),
        "getNeuralNetworkCount": len(nets),
        "getNeuralNetworkIndexListCount": len(ml.lod_neural_network_mapping.indices),
        "getNeuralNetworkIndicesForLOD": _lod_lists(ml.lod_neural_network_mapping, dna.lod_count),
        "getMeshRegionCount": [len(names[m]) if m < len(names) else 0 for m in range(mesh_count)],
        "getMeshRegionName": [list(names[m]) if m < len(names) else [] for m in range(mesh_count)],
        "getNeuralNetworkIndicesForMeshRegion": [
            [_ints(indices[m][r]) if m < len(indices) and r < len(indices[m]) else []
             for r in range(len(names[m]) if m < len(names) else 0)]
            for m in range(mesh_count)],
        "getNeuralNetworkInputIndices": [_ints(n.input_indices) for n in nets],
        "getNeuralNetworkOutputIndices": [_ints(n.output_indices) for n in nets],
        "getNeuralNetworkLayerCount": [len(n.layers) for n in nets],
        "getNeuralNetworkLayerActivationFunction": [[int(l.activation_function) for l in n.layers] for n in nets],
        "getNeuralNetworkLayerActivationFunctionParameters":
            [[_floats(l.activation_parameters) for l in n.layers] for n in nets],
        "getNeuralNetworkLayerBiases": [[_floats(l.biases) for l in n.layers] for n in nets],
        "getNeuralNetworkLayerWeights": [[_floats(l.weights) for l in n.layers] for n in nets],
    }


def _ml_ext(dna: DNA) -> dict:
    types = derived.ml_type_data(dna.ml)
    ml = dna.ml
    lods = dna.lod_count

    def per_op(fn):
        return [[[fn(op) for op in ops] for ops in t.operations] for t in types]

    return {
        "getMLTypeCount": len(types),
        "getMLOperationSetCount": [len(t.operations) for t in types],
        "getMLOperationCount": [[len(ops) for ops in t.operations] for t in types],
        "getMLOperationType": per_op(lambda op: int(op.operation_type)),
        "getMLOperationParameters": per_op(lambda op: _ints(op.parameters)),
        "getMLOperationDependencyOperationSetIndices": per_op(lambda op: _ints(op.dependency_set_indices)),
        "getMLOperationDependencyOperationIndices": per_op(lambda op: _ints(op.dependency_operation_indices)),
        "getMLOperationIndexListCount": [[len(m.indices) for m in t.lod_operation_mappings[:len(t.operations)]]
                                         for t in types],
        "getMLOperationIndicesForLOD": [[_lod_lists(m, lods) for m in t.lod_operation_mappings[:len(t.operations)]]
                                        for t in types],
        "getMLJointsInputIndices": _ints(ml.joint_input_indices) if ml else [],
        "getMLJointsOutputIndices": _ints(ml.joint_output_indices) if ml else [],
        "getMLJointsParameterKeys": _ints(ml.joint_parameter_keys) if ml else [],
        "getMLJointsParameterValues": _ints(ml.joint_parameter_values) if ml else [],
    }


def _rbf(dna: DNA) -> dict:
    from dnarig.dna.model import RBFBehavior
    rbf = dna.rbf if dna.rbf is not None else RBFBehavior()
    poses, solvers, controls = rbf.poses, rbf.solvers, rbf.pose_controls
    pc = [controls[p] if p < len(controls) else None for p in range(len(poses))]
    joint_idx = derived.rbf_pose_joint_output_indices(dna) if dna.rbf is not None else []
    joint_val = derived.rbf_pose_joint_output_values(dna, joint_idx) if dna.rbf is not None else []
    bs = derived.rbf_pose_blend_shape_channel_output_indices(dna) if dna.rbf is not None else []
    am = derived.rbf_pose_animated_map_output_indices(dna) if dna.rbf is not None else []
    return {
        "getRBFPoseCount": len(poses), "getRBFPoseName": [p.name for p in poses],
        "getRBFPoseScale": [_f(p.scale) for p in poses],
        "getRBFPoseInputControlIndices": [_ints(c.input_control_indices) if c else [] for c in pc],
        "getRBFPoseOutputControlIndices": [_ints(c.output_control_indices) if c else [] for c in pc],
        "getRBFPoseOutputControlWeights": [_floats(c.output_control_weights) if c else [] for c in pc],
        "getRBFPoseJointOutputIndices": [_ints(x) for x in joint_idx],
        "getRBFPoseJointOutputValues": [_floats(x) for x in joint_val],
        "getRBFPoseBlendShapeChannelOutputIndices": [_ints(x) for x in bs],
        # the reference sizes this cache by the solver count: poses beyond it cannot be queried
        "getRBFPoseAnimatedMapOutputIndices": [_ints(x) if p < len(solvers) else None for p, x in enumerate(am)],
        "getRBFPoseControlCount": len(rbf.pose_control_names),
        "getRBFPoseControlName": list(rbf.pose_control_names),
        "getRBFSolverCount": len(solvers),
        "getRBFSolverIndexListCount": len(rbf.lod_solver_mapping.indices),
        "getRBFSolverIndicesForLOD": _lod_lists(rbf.lod_solver_mapping, dna.lod_count),
        "getRBFSolverName": [s.name for s in solvers],
        "getRBFSolverRawControlIndices": [_ints(s.raw_control_indices) for s in solvers],
        "getRBFSolverPoseIndices": [_ints(s.pose_indices) for s in solvers],
        "getRBFSolverRawControlValues": [_floats(s.raw_control_values) for s in solvers],
        "getRBFSolverType": [int(s.solver_type) for s in solvers],
        "getRBFSolverRadius": [_f(s.radius) for s in solvers],
        "getRBFSolverAutomaticRadius": [int(s.automatic_radius) for s in solvers],
        "getRBFSolverWeightThreshold": [_f(s.weight_threshold) for s in solvers],
        "getRBFSolverDistanceMethod": [int(s.distance_method) for s in solvers],
        "getRBFSolverNormalizeMethod": [int(s.normalize_method) for s in solvers],
        "getRBFSolverFunctionType": [int(s.function_type) for s in solvers],
        "getRBFSolverTwistAxis": [int(s.twist_axis) for s in solvers],
    }


def _twist_swing(dna: DNA) -> dict:
    ts = dna.twist_swing
    twists = ts.twists if ts is not None else []
    swings = ts.swings if ts is not None else []
    out = {}
    for name, setups in (("Twist", twists), ("Swing", swings)):
        out[f"get{name}Count"] = len(setups)
        out[f"get{name}SetupTwistAxis"] = [int(s.twist_axis) for s in setups]
        out[f"get{name}InputControlIndices"] = [_ints(s.input_control_indices) for s in setups]
        out[f"get{name}OutputJointIndices"] = [_ints(s.output_joint_indices) for s in setups]
        out[f"get{name}BlendWeights"] = [_floats(s.blend_weights) for s in setups]
    return out


def _jbmd(dna: DNA) -> dict:
    joints = len(dna.definition.joint_names) if dna.definition is not None else 0
    reps = np.zeros((joints, 3), np.int64)
    if dna.joint_behavior_metadata is not None:
        have = np.asarray(dna.joint_behavior_metadata.representations).reshape(-1, 3)[:joints]
        reps[:len(have)] = have
    return {"getJointTranslationRepresentation": reps[:, 0].tolist(),
            "getJointRotationRepresentation": reps[:, 1].tolist(),
            "getJointScaleRepresentation": reps[:, 2].tolist()}


def _out_of_range(dna: DNA) -> dict:
    d = dna.definition
    lods = dna.lod_count
    jbmd = dna.joint_behavior_metadata
    joints = len(d.joint_names) if d is not None else 0
    rot = 0
    if jbmd is not None and joints < len(jbmd.representations):
        rot = int(np.asarray(jbmd.representations).reshape(-1, 3)[joints, 1])
    return {
        "getJointName(jointCount)": "",
        "getJointParentIndex(jointCount)": 65535,
        "getGUIControlName(guiControlCount)": "",
        "getRawControlName(rawControlCount)": "",
        "getJointIndicesForLOD(lodCount)": _ints(d.lod_joint_mapping.for_lod(lods)) if d is not None else [],
        "getBlendShapeChannelIndicesForLOD(lodCount)":
            _ints(d.lod_blend_shape_mapping.for_lod(lods)) if d is not None else [],
        "getMetaDataKey(metaDataCount)": "",
        "getMetaDataValue('no-such-key')": dict(dna.descriptor.metadata).get("no-such-key", ""),
        "getVertexPositionCount(meshCount)": 0,
        "getJointGroupValues(jointGroupCount)": [],
        "getRBFPoseScale(poseCount)": 0.0,
        "getJointRotationRepresentation(jointCount)": rot,
        "getNeuralNetworkLayerCount(neuralNetworkCount)": 0,
    }


def reference_view(dna: DNA) -> dict:
    """Everything the reference reader's getters return for ``dna``, structured like the
    golden ``<rig>.content*.json`` files."""
    return {
        "header": {"getFileFormatGeneration": int(dna.version.generation),
                   "getFileFormatVersion": int(dna.version.version)},
        "descriptor": _descriptor(dna),
        "definition": _definition(dna),
        "behavior": _behavior(dna),
        "geometry": _geometry(dna),
        "machineLearnedBehavior": _ml(dna),
        "machineLearnedBehaviorExt": _ml_ext(dna),
        "rbfBehavior": _rbf(dna),
        "twistSwingBehavior": _twist_swing(dna),
        "jointBehaviorMetadata": _jbmd(dna),
        "outOfRange": _out_of_range(dna),
    }


# ------------------------------------------------------------------------------ comparison

def _pointer(parts: tuple) -> str:
    return "".join("/" + str(p).replace("~", "~0").replace("/", "~1") for p in parts)


def _same_scalar(a: Any, b: Any) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        fa, fb = np.float32(a), np.float32(b)
        if math.isnan(fa) or math.isnan(fb):
            return math.isnan(fa) and math.isnan(fb)
        return fa.view(np.uint32) == fb.view(np.uint32)
    return a == b


def _walk(golden: Any, ours: Any, parts: tuple) -> Iterator[str]:
    if isinstance(golden, dict) and isinstance(ours, dict):
        for k in golden:
            if k not in ours:
                yield _pointer(parts + (k,)) + " (missing)"
            else:
                yield from _walk(golden[k], ours[k], parts + (k,))
        for k in ours:
            if k not in golden:
                yield _pointer(parts + (k,)) + " (unexpected)"
        return
    if isinstance(golden, list) and isinstance(ours, list):
        if len(golden) != len(ours):
            yield _pointer(parts) + f" (length {len(ours)}, expected {len(golden)})"
            return
        if golden and not isinstance(golden[0], (list, dict)) and _flat_equal(golden, ours):
            return
        for i, (g, o) in enumerate(zip(golden, ours)):
            yield from _walk(g, o, parts + (i,))
        return
    if isinstance(golden, (list, dict)) or isinstance(ours, (list, dict)):
        yield _pointer(parts) + f" (got {_short(ours)}, expected {_short(golden)})"
        return
    if not _same_scalar(golden, ours):
        yield _pointer(parts) + f" (got {_short(ours)}, expected {_short(golden)})"


def _flat_equal(golden: list, ours: list) -> bool:
    """Fast check of two equally long lists of scalars: equal values, equal types, and for
    floats equal float32 bit patterns (so -0.0 != 0.0)."""
    if golden != ours or any(type(g) is not type(o) for g, o in zip(golden, ours)):
        return False
    if isinstance(golden[0], float) and all(type(g) is float for g in golden):
        a = np.asarray(golden, np.float32).view(np.uint32)
        b = np.asarray(ours, np.float32).view(np.uint32)
        return bool(np.array_equal(a, b))
    return True


def _short(x: Any) -> str:
    s = repr(x) if isinstance(x, str) else json.dumps(x)
    return s if len(s) <= 80 else s[:77] + "..."


def diff_paths(golden: Any, ours: Any, limit: Optional[int] = 50) -> list[str]:
    """JSON-pointer paths (with a short note) where ``ours`` differs from ``golden``: missing
    or unexpected keys, list lengths, values; floats compare as float32 (bit-exact, -0 != 0),
    ints must stay ints. At most ``limit`` paths (``None``: all)."""
    out = []
    for p in _walk(golden, ours, ()):
        out.append(p)
        if limit is not None and len(out) >= limit:
            break
    return out

"""Coordinate-system conversion against the reference's ``coordsys_transform`` golden loads.

The golden files come from the reference reader loading ``<rig>.dna`` with
``CoordinateSystemTransformPolicy::Transform`` to x=left, y=up, z=back, rotation sequence zyx,
rotation signs (-1, +1, -1), face winding cw (conformance README, "Filtered loads").

Tolerance: none. Every converted float is compared as a float32 bit pattern (so even the
sign of zero must agree): the conversion repeats the reference's float32 operations in the
same order and reproduces the C library's ``sinf``/``cosf``/``atan2f``/``asinf`` bit for bit,
so there is no rounding left to tolerate. Integer data (indices, LOD counts, enums) must be
equal.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

import dnarig
from dnarig.dna.coordsys import CoordinateConvention, change_of_basis, transform_coordinate_system
from dnarig.dna.libm32 import asinf, atan2f, cosf, sinf
from dnarig.dna.rotations import euler_to_matrix, euler_to_quaternion, matrix_to_euler, quaternion_to_euler
from dnarig.dna import derived
from dnarig.dna.codecs import Ragged
from dnarig.dna.model import DNA, Descriptor, Geometry, Mesh
from support.reference_view import corpus_dir, diff_paths, load_json, reference_view

F32 = np.float32


CORPUS = corpus_dir()

#: the reader configuration of the ``coordsys_transform`` golden files
GOLDEN_TARGET = CoordinateConvention(axes=("left", "up", "back"), rotation_sequence="zyx",
                                     rotation_sign=(-1, 1, -1), face_winding_order="cw")


def _golden_rigs() -> list:
    """(rig, golden file) for every rig that has a ``coordsys_transform`` load."""
    rigs = json.loads((CORPUS / "manifest.json").read_text())["rigs"]
    out = []
    for name, rig in sorted(rigs.items()):
        entry = rig.get("files", {}).get("filtered_content", {}).get("coordsys_transform")
        if entry and (CORPUS / entry["file"]).exists():
            out.append((name, entry["file"]))
    return out


GOLDEN = _golden_rigs()
assert len(GOLDEN) == 4, "tiny, small, medium and ml_ext carry coordsys_transform golden files"


_cache: dict = {}


def _case(rig: str, golden_file: str):
    """(transformed DNA, golden content), read once per rig."""
    if rig not in _cache:
        dna = dnarig.read(CORPUS / f"{rig}.dna", coordinate_system=GOLDEN_TARGET)
        _cache[rig] = (dna, load_json(CORPUS / golden_file))
    return _cache[rig]


@pytest.fixture(params=GOLDEN, ids=[r for r, _ in GOLDEN])
def case(request):
    return _case(*request.param)


def assert_bits(ours, golden, what: str) -> None:
    """float32 arrays equal bit for bit (shape included)."""
    a = np.ascontiguousarray(ours, F32).reshape(-1)
    b = np.asarray(golden, np.float64).astype(F32).reshape(-1)
    assert a.shape == b.shape, f"{what}: {a.shape} values, expected {b.shape}"
    diff = np.flatnonzero(a.view(np.uint32) != b.view(np.uint32))
    assert len(diff) == 0, (f"{what}: {len(diff)} of {len(a)} values differ, first at {diff[0]}: "
                            f"{a[diff[0]]!r} vs {b[diff[0]]!r}")


def ints(a) -> list:
    return np.asarray(a).astype(np.int64).tolist()


# ------------------------------------------------------------------------------ golden loads

def test_descriptor_and_header(case):
    dna, golden = case
    g = golden["descriptor"]
    d = dna.descriptor
    assert d.coordinate_system == tuple(g["getCoordinateSystem"][k] for k in "xyz")
    assert d.rotation_sequence == g["getRotationSequence"]
    assert d.rotation_sign == tuple(g["getRotationSign"][k] for k in "xyz")
    assert d.face_winding_order == g["getFaceWindingOrder"]
    assert (d.translation_unit, d.rotation_unit) == (g["getTranslationUnit"], g["getRotationUnit"])
    assert tuple(dna.version) == (golden["header"]["getFileFormatGeneration"],
                                  golden["header"]["getFileFormatVersion"])


def test_neutral_joints(case):
    dna, golden = case
    g = golden["definition"]
    assert_bits(dna.definition.neutral_joint_translations, g["getNeutralJointTranslation"], "translations")
    assert_bits(dna.definition.neutral_joint_rotations, g["getNeutralJointRotation"], "rotations")


def test_joint_groups(case):
    dna, golden = case
    g = golden["behavior"]
    b = dna.behavior
    assert (b.joint_row_count, b.joint_column_count) == (g["getJointRowCount"], g["getJointColumnCount"])
    groups = b.joint_groups
    assert len(groups) == g["getJointGroupCount"]
    assert [ints(x.lods) for x in groups] == g["getJointGroupLODs"]
    assert [ints(x.input_indices) for x in groups] == g["getJointGroupInputIndices"]
    assert [ints(x.output_indices) for x in groups] == g["getJointGroupOutputIndices"]
    assert [ints(x.joint_indices) for x in groups] == g["getJointGroupJointIndices"]
    for i, group in enumerate(groups):
        assert group.values.dtype == F32
        assert len(group.values) == len(group.input_indices) * len(group.output_indices)
        assert_bits(group.values, g["getJointGroupValues"][i], f"joint group {i} values")


def test_geometry(case):
    dna, golden = case
    g = golden["geometry"]
    meshes = dna.geometry.meshes
    assert len(meshes) == golden["definition"]["getMeshCount"] == len(g["getVertexPosition"])
    for m, mesh in enumerate(meshes):
        assert_bits(mesh.positions, g["getVertexPosition"][m], f"mesh {m} positions")
        assert_bits(mesh.normals, g["getVertexNormal"][m], f"mesh {m} normals")
        assert mesh.faces.tolist() == g["getFaceVertexLayoutIndices"][m], f"mesh {m} faces"
        targets = mesh.blend_shape_targets
        assert len(targets) == len(g["getBlendShapeTargetDelta"][m])
        for t, target in enumerate(targets):
            assert_bits(target.deltas, g["getBlendShapeTargetDelta"][m][t], f"mesh {m} target {t} deltas")
            assert ints(target.vertex_indices) == g["getBlendShapeTargetVertexIndices"][m][t]
        # what the conversion must not touch
        assert_bits(mesh.texture_coordinates, g["getVertexTextureCoordinate"][m], f"mesh {m} uvs")
        assert_bits(mesh.skin_weights.weights.values,
                    [w for v in g["getSkinWeightsValues"][m] for w in v], f"mesh {m} skin weights")


def test_rbf_targets(case):
    dna, golden = case
    g = golden["rbfBehavior"]
    solvers = dna.rbf.solvers
    assert len(solvers) == g["getRBFSolverCount"]
    for s, solver in enumerate(solvers):
        assert_bits(solver.raw_control_values, g["getRBFSolverRawControlValues"][s], f"solver {s} targets")
    assert ints([s.twist_axis for s in solvers]) == g["getRBFSolverTwistAxis"]


def test_twist_swing_untouched(case):
    dna, golden = case
    g = golden["twistSwingBehavior"]
    ts = dna.twist_swing
    assert ints([t.twist_axis for t in ts.twists]) == g["getTwistSetupTwistAxis"]
    assert ints([t.twist_axis for t in ts.swings]) == g["getSwingSetupTwistAxis"]
    for i, t in enumerate(ts.twists):
        assert_bits(t.blend_weights, g["getTwistBlendWeights"][i], f"twist {i} weights")


def test_derived_getters(case):
    """Getters the reference derives from the converted joint groups."""
    dna, golden = case
    assert [ints(x) for x in derived.joint_variable_attribute_indices(dna)] == \
        golden["behavior"]["getJointVariableAttributeIndices"]
    g = golden["rbfBehavior"]
    assert [ints(x) for x in derived.rbf_pose_joint_output_indices(dna)] == g["getRBFPoseJointOutputIndices"]
    for p, values in enumerate(derived.rbf_pose_joint_output_values(dna)):
        assert_bits(values, g["getRBFPoseJointOutputValues"][p], f"pose {p} joint output values")


def test_full_reference_view(case):
    """Every getter, if the shared reference view helper is available."""
    dna, golden = case
    assert diff_paths(golden, reference_view(dna), limit=20) == []


# ------------------------------------------------------------------------------ API and invariants

def test_forms_agree():
    """Object, keyword, mapping and ``read(coordinate_system=...)`` forms give the same DNA."""
    rig = GOLDEN[0][0]
    path = CORPUS / f"{rig}.dna"
    expected = dnarig.to_bytes(_case(*GOLDEN[0])[0])
    by_keywords = dnarig.read(path)
    transform_coordinate_system(by_keywords, axes=(0, 2, 5), rotation_sequence=5, rotation_sign=("-", "+", "-"),
                                face_winding_order=1)
    by_object = dnarig.read(path)
    transform_coordinate_system(by_object, GOLDEN_TARGET)
    by_mapping = dnarig.read(path, coordinate_system={"axes": ("left", "up", "back"), "rotation_sequence": "zyx",
                                                      "rotation_sign": (-1, 1, -1), "face_winding_order": "cw"})
    for dna in (by_keywords, by_object, by_mapping):
        assert dnarig.to_bytes(dna) == expected


@pytest.mark.parametrize("rig", [r for r, _ in GOLDEN])
def test_identity_is_a_no_op(rig):
    path = CORPUS / f"{rig}.dna"
    plain = dnarig.read(path)
    before = dnarig.to_bytes(plain)
    same = CoordinateConvention.of(plain)
    for dna in (dnarig.read(path, coordinate_system=same), dnarig.read(path)):
        transform_coordinate_system(dna, same)
        transform_coordinate_system(dna)                      # nothing given: keep everything
        assert dnarig.to_bytes(dna) == before
        assert dna.version == plain.version


def test_older_file_is_raised_to_2_8():
    dna = dnarig.read(CORPUS / "tiny.v24.dna", coordinate_system=GOLDEN_TARGET)
    assert tuple(dna.version) == (2, 8)
    back = dnarig.read(dnarig.to_bytes(dna))
    assert CoordinateConvention.of(back) == GOLDEN_TARGET
    assert_bits(back.definition.neutral_joint_rotations, dna.definition.neutral_joint_rotations, "round trip")


def test_convention_parsing_and_validation():
    c = CoordinateConvention(("LEFT", "up", 5), "zyx", ("-", 1, "negative"), "cw")
    assert (c.axes, c.rotation_sequence, c.rotation_sign, c.face_winding_order) == ((0, 2, 5), 5, (-1, 1, -1), 1)
    assert CoordinateConvention.coerce({"face_winding_order": 0}, base=c).replace(rotation_sequence=0) == \
        CoordinateConvention((0, 2, 5), 0, (-1, 1, -1), 0)
    with pytest.raises(ValueError):
        CoordinateConvention(("left", "up", "left"))          # not a basis
    with pytest.raises(ValueError):
        CoordinateConvention(("left", "up", "back"), "abc")
    with pytest.raises(ValueError):
        CoordinateConvention(("left", "up", "back"), rotation_sign=(1, 0, 1))
    with pytest.raises(ValueError):
        CoordinateConvention(("left", "up", "back"), face_winding_order=2)
    with pytest.raises(TypeError):
        CoordinateConvention.coerce({"axis": (0, 2, 5)})
    with pytest.raises(TypeError):
        CoordinateConvention.coerce({"rotation_sequence": 0})  # no axes and no base


def test_change_of_basis():
    assert np.array_equal(change_of_basis(("right", "up", "front"), ("left", "up", "back")), np.diag([-1, 1, -1]))
    cm = change_of_basis(("right", "up", "front"), ("right", "front", "up"))   # y-up to z-up
    assert np.array_equal(np.array([[1, 2, 3]], F32) @ cm, [[1, 3, 2]])


def _mesh_dna(axes, winding) -> DNA:
    mesh = Mesh()
    mesh.positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], F32)
    mesh.normals = np.array([[0, 0, 1]] * 4, F32)
    mesh.faces = Ragged.from_arrays([[0, 1, 2], [1, 3, 2, 0]], np.uint32)
    dna = DNA(descriptor=Descriptor(), geometry=Geometry([mesh]))
    dna.descriptor.coordinate_system = axes
    dna.descriptor.face_winding_order = winding
    return dna


def test_face_winding_follows_handedness():
    """Faces are reversed when the source winding, seen after the change of basis, differs
    from the requested one: a mirror (handedness change) inverts how the order looks."""
    src = (1, 2, 4)                                           # right, up, front
    cases = [((0, 2, 5), 0, 0, False),                        # rotation by 180 degrees: same look
             ((0, 2, 5), 0, 1, True),
             ((0, 2, 4), 0, 0, True),                         # mirror in x: ccw looks cw
             ((0, 2, 4), 0, 1, False)]
    for dst, src_winding, dst_winding, reversed_ in cases:
        dna = _mesh_dna(src, src_winding)
        transform_coordinate_system(dna, axes=dst, face_winding_order=dst_winding)
        expected = [[2, 1, 0], [0, 2, 3, 1]] if reversed_ else [[0, 1, 2], [1, 3, 2, 0]]
        assert dna.geometry.meshes[0].faces.tolist() == expected, (dst, src_winding, dst_winding)
        assert dna.descriptor.face_winding_order == dst_winding


def test_winding_only_change_keeps_positions():
    dna = _mesh_dna((1, 2, 4), 0)
    before = dna.geometry.meshes[0].positions.copy()
    transform_coordinate_system(dna, face_winding_order="cw")
    assert_bits(dna.geometry.meshes[0].positions, before, "positions")
    assert dna.geometry.meshes[0].faces.tolist() == [[2, 1, 0], [0, 2, 3, 1]]


def _group_dna(lods, inputs, outputs, values) -> DNA:
    from dnarig.dna.model import Behavior, Definition, JointGroup
    g = JointGroup(np.array(lods, np.uint16), np.array(inputs, np.uint16), np.array(outputs, np.uint16),
                   np.array(values, F32).reshape(-1), np.array(sorted({o // 9 for o in outputs}), np.uint16))
    dna = DNA(descriptor=Descriptor(), definition=Definition(), behavior=Behavior())
    dna.descriptor.coordinate_system = (1, 2, 4)
    dna.descriptor.rotation_unit = 1                          # radians
    dna.behavior.joint_groups = [g]
    return dna


def test_joint_group_expansion_and_defragmentation():
    """Rows expand to all 9 attributes per joint; zero rows and columns go; LOD row counts
    follow (the count of a LOD ends after the 9th attribute of its last joint, then loses
    the removed rows before it)."""
    # joint 2: tx (col 0) and sx (col 1); joint 5: ty (col 0); column 2 is all zero
    dna = _group_dna(lods=[3, 2], inputs=[7, 8, 9], outputs=[18, 24, 46],
                     values=[[2.0, 0.0, 0.0], [0.0, -0.5, 0.0], [3.0, 0.0, 0.0]])
    transform_coordinate_system(dna, axes=("left", "up", "back"))
    g = dna.behavior.joint_groups[0]
    assert ints(g.output_indices) == [18, 24, 46]
    assert ints(g.input_indices) == [7, 8]
    assert ints(g.lods) == [3, 2]
    assert_bits(g.values, [-2.0, 0.0, 0.0, 0.5, 3.0, 0.0], "values")   # tx negated, |sx|, ty kept


def test_joint_group_all_zero_and_empty():
    dna = _group_dna(lods=[2, 1, 0], inputs=[1, 2], outputs=[9, 10], values=[[0.0, 0.0], [0.0, 0.0]])
    transform_coordinate_system(dna, axes=("left", "up", "back"))
    g = dna.behavior.joint_groups[0]
    assert (ints(g.lods), ints(g.input_indices), ints(g.output_indices), len(g.values)) == ([0, 0, 0], [], [], 0)
    dna = _group_dna(lods=[1], inputs=[], outputs=[9], values=[])
    transform_coordinate_system(dna, axes=("left", "up", "back"))
    g = dna.behavior.joint_groups[0]
    assert (ints(g.lods), ints(g.output_indices), len(g.values)) == ([0], [], 0)


# ------------------------------------------------------------------------------ rotation maths

SEQUENCES = range(6)
SIGNS = list(itertools.product((1, -1), repeat=3))


@pytest.mark.parametrize("sequence", SEQUENCES)
def test_matrix_round_trip(sequence):
    """matrix -> Euler recovers the angles (middle angle within +-80 degrees), every sign set."""
    rng = np.random.default_rng(sequence)
    e = rng.uniform(-3.0, 3.0, (500, 3)).astype(F32)
    middle = {0: 1, 1: 2, 2: 0, 3: 2, 4: 0, 5: 1}[sequence]
    e[:, middle] = rng.uniform(-1.4, 1.4, 500).astype(F32)
    for signs in SIGNS:
        back = matrix_to_euler(euler_to_matrix(e, sequence, signs), sequence, signs)
        np.testing.assert_allclose(back, e, atol=2e-5)


@pytest.mark.parametrize("sequence", SEQUENCES)
def test_quaternion_round_trip(sequence):
    rng = np.random.default_rng(10 + sequence)
    e = rng.uniform(-3.0, 3.0, (500, 3)).astype(F32)
    middle = {0: 1, 1: 2, 2: 0, 3: 2, 4: 0, 5: 1}[sequence]
    e[:, middle] = rng.uniform(-1.4, 1.4, 500).astype(F32)
    for signs in SIGNS:
        q = euler_to_quaternion(e, sequence, signs)
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-6)
        np.testing.assert_allclose(quaternion_to_euler(q, sequence, signs), e, atol=5e-5)


def test_matrix_and_quaternion_conventions_agree():
    """The matrix of a sequence and its quaternion describe the same rotation (row vectors)."""
    rng = np.random.default_rng(3)
    e = rng.uniform(-3, 3, (200, 3)).astype(F32)
    for sequence in SEQUENCES:
        for signs in SIGNS:
            m = euler_to_matrix(e, sequence, signs).astype(np.float64)
            x, y, z, w = euler_to_quaternion(e, sequence, signs).astype(np.float64).T
            # row-vector matrix of the unit quaternion
            q = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1),
                          np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], -1),
                          np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1)], 1)
            np.testing.assert_allclose(m, q, atol=2e-6)


# C library results (glibc 2.36, x86-64) where they are not the correctly rounded value, as
# (input bits, [second input bits,] result bits): the conversion depends on these exact bits.
LIBM_VECTORS = {
    "sinf": [(0x40BAE423, 0xBEDB64E5), (0x3F13759F, 0x3F0B707A), (0xC0696AEC, 0x3EF7F5A5),
             (0x476669FE, 0xBF062146), (0x4568D65B, 0xBF01C909)],
    "cosf": [(0xC0A5093F, 0x3EDC63C1), (0x3FEC767E, 0xBE8BCE2E), (0x40139B26, 0xBF2BC63F),
             (0xBF8A1F45, 0x3EF1BC5C)],
    "asinf": [(0xBE707A0D, 0xBE72BE6E), (0x3F497946, 0x3F67EBD2), (0x3EDEF833, 0x3EE6B25E),
              (0xBF12E831, 0xBF1C77FE)],
    "atan2f": [(0x3DD5A2A8, 0x3E4030A1, 0x3F01DD10), (0x3FD11CBC, 0xBF71D8E9, 0x400615E2),
               (0xBF1FA4C3, 0x3FD96B66, 0xBEB42667), (0x3F8F3A18, 0xBFB7B486, 0x401EAE2A)],
}


def _f(bits: int) -> np.ndarray:
    return np.array([bits], np.uint32).view(F32)


@pytest.mark.parametrize("name", sorted(LIBM_VECTORS))
def test_c_library_functions(name):
    fn = {"sinf": sinf, "cosf": cosf, "asinf": asinf, "atan2f": atan2f}[name]
    for *args, expected in LIBM_VECTORS[name]:
        got = fn(*[_f(a) for a in args])
        assert int(got.view(np.uint32)[0]) == expected, (name, [hex(a) for a in args])


def test_c_library_functions_are_accurate_and_special_cases():
    rng = np.random.default_rng(5)
    x = rng.uniform(-50, 50, 20000).astype(F32)
    ulp = lambda r, ref: np.abs(r.astype(np.float64) - ref) / np.spacing(np.abs(ref).astype(F32))  # noqa: E731
    assert ulp(sinf(x), np.sin(x.astype(np.float64))).max() <= 1
    assert ulp(cosf(x), np.cos(x.astype(np.float64))).max() <= 1
    u = rng.uniform(-1, 1, 20000).astype(F32)
    assert ulp(asinf(u), np.arcsin(u.astype(np.float64))).max() <= 1.5
    y = rng.uniform(-5, 5, 20000).astype(F32)
    assert ulp(atan2f(y, x), np.arctan2(y.astype(np.float64), x.astype(np.float64))).max() <= 2
    z = F32(0)
    special = atan2f(np.array([0.0, -0.0, 0.0, -0.0, 1.0, -1.0], F32), np.array([1.0, 1.0, -1.0, -1.0, 0.0, 0.0], F32))
    assert special.tolist() == [0.0, -0.0, float(F32(np.pi)), -float(F32(np.pi)), float(F32(np.pi / 2)),
                                -float(F32(np.pi / 2))]
    assert np.signbit(special[1]) and not np.signbit(special[0])
    assert sinf(np.array([-0.0], F32)).view(np.uint32)[0] == 0x80000000 and cosf(np.array([z]))[0] == 1
    assert np.isnan(asinf(np.array([1.5], F32))[0]) and asinf(np.array([1.0], F32))[0] == F32(np.pi / 2)

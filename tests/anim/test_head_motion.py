"""Head rotation of a take (Live Link Face headYaw/Pitch/Roll) turns the rig's head joint the
documented way, on the demo head and on the synthetic MetaHuman head, and lands in the .glb."""
from pathlib import Path

import numpy as np
import pytest

import dnarig
from dnarig.anim.head import HeadMotion, apply_head_motion, head_motion
from dnarig.anim.mapping import map_take
from dnarig.anim.take import Take
from dnarig.exchange import read_take
from dnarig.mesh.deform import DeformableMesh
from dnarig.rigs.demo_head import demo_head
from dnarig.rigs.synth import synthesize

ANIM = Path(__file__).resolve().parents[1] / "data" / "anim"


def test_live_link_face_angle_convention_measured_on_the_real_eyes():
    """The convention the head follows, measured on the eyes of a real take (ARKit's shapes say
    where the eye looks): yaw rises as the left eye turns to the subject's right (eyeLookInLeft)
    and falls as it turns out to the left; pitch rises as the eye looks down."""
    take = read_take(ANIM / "llf_alexdjulin_apfel.csv.gz").resample()

    def corr(a, b):
        return np.corrcoef(take.curve(a), take.curve(b))[0, 1]
    assert corr("leftEyeYaw", "eyeLookOutLeft") < -0.5 and corr("leftEyeYaw", "eyeLookInLeft") > 0.5
    assert corr("rightEyeYaw", "eyeLookOutRight") > 0.5  # the right eye's "out" is the subject's right
    assert corr("leftEyePitch", "eyeLookDownLeft") > 0.5 and corr("leftEyePitch", "eyeLookUpLeft") < -0.5


@pytest.fixture(scope="module", params=["demo", "metahuman-head"])
def head(request):
    dna = demo_head() if request.param == "demo" else synthesize("metahuman-head", seed=0, geometry=True)
    rig = dnarig.Rig(dna, rotation="euler")
    mesh = DeformableMesh.from_dna(dna, 0)
    return rig, mesh


# angles (yaw, pitch, roll) radians -> which part of the head moves along which rig axis, which way
# (+x the subject's left, +y up, +z forward): yaw > 0 turns the face to the subject's right,
# pitch > 0 tips it down, roll > 0 tilts the top of the head towards the subject's right shoulder
CASES = {"yaw": ((0.3, 0, 0), "face", 0, -1), "pitch": ((0, 0.3, 0), "face", 1, -1),
         "roll": ((0, 0, 0.3), "crown", 0, -1), "yaw<0": ((-0.3, 0, 0), "face", 0, +1),
         "pitch<0": ((0, -0.3, 0), "face", 1, +1), "roll<0": ((0, 0, -0.3), "crown", 0, +1)}


def test_head_turns_the_documented_way(head):
    rig, mesh = head
    angles = np.array([[0, 0, 0]] + [c[0] for c in CASES.values()], np.float32)
    rest_out = rig.evaluate(gui=np.zeros((len(angles), len(rig.gui_names)), np.float32), raw=rig.rest_raw)
    out = apply_head_motion(rest_out, rig, HeadMotion(30.0, angles))
    posed = rig.deform(out, mesh, normals=False)[0]
    rest = mesh.positions.astype(np.float64)
    np.testing.assert_allclose(posed[0], rest, atol=1e-4)  # zero angles leave the rest pose
    centre = rest.mean(axis=0)
    regions = {"face": rest[:, 2] > np.percentile(rest[:, 2], 90), "crown": rest[:, 1] > np.percentile(rest[:, 1], 90)}
    size = np.ptp(rest, axis=0).max()
    for k, (name, (_, region, axis, sign)) in enumerate(CASES.items(), start=1):
        d = (posed[k] - rest)[regions[region]].mean(axis=0)
        assert sign * d[axis] > 0.05 * size, (name, d)  # 0.3 rad moves the face about 0.1 of the head's size
        assert abs(d[axis]) >= np.abs(d).max() - 1e-9, (name, d)
    # a turn keeps the distances between vertices (the head turns rigidly where it is skinned to it)
    turned = np.linalg.norm(posed[1] - posed[1].mean(0), axis=1)
    assert np.isclose(np.median(turned), np.median(np.linalg.norm(rest - centre, axis=1)), rtol=0.02)


def test_head_motion_of_a_take_follows_its_grid_and_is_absent_when_tracking_is_off():
    dao = read_take(ANIM / "llv_dao.gesichter")
    motion = head_motion(dao)
    clip = map_take(dao, demo_head())
    assert motion is not None and motion.frame_count == clip.frame_count and motion.fps == clip.fps
    raw = dao.resample().values[:, [dao.names.index(c) for c in ("headYaw", "headPitch", "headRoll")]]
    # calibration only subtracts the median pose: the swing is the capture's, less the jitter filtered out
    np.testing.assert_allclose(np.ptp(motion.angles, axis=0), np.ptp(raw, axis=0), rtol=0.25)
    unfiltered = head_motion(dao, neutral="none", filter="none")
    np.testing.assert_allclose(unfiltered.angles, raw, atol=1e-6)
    assert head_motion(read_take(ANIM / "llf_alexdjulin_apfel.csv.gz")) is None  # head rotation off
    assert head_motion(Take(("jawOpen",), np.zeros((2, 1)), [0, 0.1], [True, True], 10.0)) is None


def test_the_mapping_table_names_the_head_joint_and_curves(tmp_path):
    import json
    from dnarig.anim.mapping import DEFAULT_MAPPING, Mapping
    from dnarig.errors import ClipError
    dao = read_take(ANIM / "llv_dao.gesichter")
    doc = json.loads(DEFAULT_MAPPING.read_text())
    assert doc["head"]["joint"] == "head" and head_motion(dao).joint == "head"
    doc["head"] = {"joint": "neck_01", "yaw": "headyaw", "pitch": "HeadPitch", "roll": "headRoll"}
    neck = head_motion(dao, mapping=Mapping.from_dict(doc))
    assert neck.joint == "neck_01"
    np.testing.assert_array_equal(neck.angles, head_motion(dao).angles)
    del doc["head"]
    assert head_motion(dao, mapping=Mapping.from_dict(doc)) is None  # a table without a head entry
    doc["head"] = {"joint": "head", "yaw": "headYaw"}
    with pytest.raises(ClipError, match="head"):
        Mapping.from_dict(doc)

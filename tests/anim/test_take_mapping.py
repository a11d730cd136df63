"""Every mapping entry the demo head can show moves the expected region of its mesh the expected way; every
entry drives the MetaHuman expressions its ARKit / FACS meaning names (sign and side) on the synthetic MetaHuman head."""
import numpy as np
import pytest

import dnarig
from dnarig.rigs.demo_head import demo_head
from dnarig.mesh.deform import DeformableMesh
from dnarig.anim.mapping import default_mapping, map_take
from dnarig.anim.take import Take

# region, axis, sign: what each source curve must do to the subject's face (+x = subject's left, +y up,
# +z forward), written from the FACS / ARKit descriptions, not from the mapping table
FACE = {
    "jawOpen": [("jaw", "y", -1)], "jawLeft": [("jaw", "x", +1)], "jawRight": [("jaw", "x", -1)],
    "eyeBlinkLeft": [("lid_L", "y", -1)], "eyeBlinkRight": [("lid_R", "y", -1)],
    "eyeLookOutLeft": [("pupil_L", "x", +1)], "eyeLookInLeft": [("pupil_L", "x", -1)],
    "eyeLookOutRight": [("pupil_R", "x", -1)], "eyeLookInRight": [("pupil_R", "x", +1)],
    "eyeLookUpLeft": [("pupil_L", "y", +1)], "eyeLookDownLeft": [("pupil_L", "y", -1)],
    "eyeLookUpRight": [("pupil_R", "y", +1)], "eyeLookDownRight": [("pupil_R", "y", -1)],
    "browInnerUp": [("brow_L", "y", +1), ("brow_R", "y", +1)],
    "browDownLeft": [("brow_L", "y", -1)], "browDownRight": [("brow_R", "y", -1)],
    "mouthSmileLeft": [("corner_L", "y", +1)], "mouthSmileRight": [("corner_R", "y", +1)],
    "mouthFrownLeft": [("corner_L", "y", -1)], "mouthFrownRight": [("corner_R", "y", -1)],
    "mouthPucker": [("lips", "z", +1)],
    "AU01": [("brow_L", "y", +1), ("brow_R", "y", +1)], "AU04": [("brow_L", "y", -1), ("brow_R", "y", -1)],
    "AU12": [("corner_L", "y", +1), ("corner_R", "y", +1)], "AU15": [("corner_L", "y", -1), ("corner_R", "y", -1)],
    "AU26": [("jaw", "y", -1)], "AU43": [("lid_L", "y", -1), ("lid_R", "y", -1)],
    "AU45": [("lid_L", "y", -1), ("lid_R", "y", -1)],
    # Live Link Face angles (radians): yaw > 0 turns the eye to the subject's right, pitch > 0 looks down
    "leftEyeYaw": [("pupil_L", "x", -1)], "rightEyeYaw": [("pupil_R", "x", -1)],
    "leftEyePitch": [("pupil_L", "y", -1)], "rightEyePitch": [("pupil_R", "y", -1)],
}
AXIS = {"x": 0, "y": 1, "z": 2}


@pytest.fixture(scope="module")
def head():
    dna = demo_head()
    rig = dnarig.Rig(dna)
    meshes = [DeformableMesh.from_dna(dna, m) for m in range(3)]
    rest = [m.positions.astype(np.float64) for m in meshes]
    eye_y = rest[1][:, 1].mean()
    return dna, rig, meshes, rest, eye_y


def _regions(rest, eye_y):
    """Vertex masks per mesh (head, left eye, right eye) of each named region of the rest face."""
    h = rest[0]
    x, y, z = h[:, 0], h[:, 1], h[:, 2]
    front = z > 3.0
    none = [np.zeros(len(r), bool) for r in rest]

    def on_head(mask):
        return [mask, none[1], none[2]]

    def pupil(k):
        e = rest[k]
        out = list(none)
        out[k] = e[:, 2] > e[:, 2].max() - 0.4
        return out
    out = {"pupil_L": pupil(1), "pupil_R": pupil(2), "jaw": on_head(front & (y < eye_y - 9) & (np.abs(x) < 3))}
    for s, sign in (("L", 1), ("R", -1)):
        ex = rest[1 if s == "L" else 2][:, 0].mean()
        side = sign * x > 0
        out[f"lid_{s}"] = on_head(front & side & (np.abs(x - ex) < 0.8) & (y > eye_y) & (y < eye_y + 1.6))
        out[f"brow_{s}"] = on_head(front & side & (np.abs(x - ex) < 2.5) & (y > eye_y + 1.8) & (y < eye_y + 4.5))
        out[f"corner_{s}"] = on_head(front & side & (sign * x > 2.5) & (y < eye_y - 4) & (y > eye_y - 8))
    out["lips"] = on_head(front & (np.abs(x) < 1.5) & (y < eye_y - 4) & (y > eye_y - 8))
    return out


def _value(curve):
    return 0.3 if curve.endswith(("Yaw", "Pitch")) else 1.0


def _displacement(head, curve):
    dna, rig, meshes, rest, _ = head
    take = Take((curve,), np.full((2, 1), _value(curve)), [0.0, 1 / 30], [True, True], 30.0)
    clip = map_take(take, dna, neutral="none", filter="none")
    out = rig.evaluate(gui=clip.to_controls(rig)[:1], raw=rig.rest_raw)
    return [rig.deform(out, m, normals=False)[0][0] - r for m, r in zip(meshes, rest)]


def _shown(rig, curve):
    targets = [t for _, n, t in default_mapping().entries() if n == curve][0]
    return all(c in rig.gui_names for c in targets)


@pytest.mark.parametrize("curve", sorted(FACE))
def test_entry_moves_its_region_the_expected_way(head, curve):
    d = _displacement(head, curve)
    regions = _regions(head[3], head[4])
    for region, axis, sign in FACE[curve]:
        masks = regions[region]
        moved = np.concatenate([dm[m] for dm, m in zip(d, masks)])
        assert len(moved) > 0, region
        mean = moved.mean(axis=0)
        # the region moves at least 0.1 cm, mostly along the expected axis, the expected way
        assert sign * mean[AXIS[axis]] > 0.1, (region, mean)
        assert abs(mean[AXIS[axis]]) >= 0.5 * np.abs(mean).max(), (region, mean)
    # and it is the region that moves: the rest of the face moves less than the region does
    peak = max(np.linalg.norm(dm, axis=1).max() for dm in d)
    inside = max(np.linalg.norm(np.concatenate([dm[m] for dm, m in zip(d, regions[r])]), axis=1).max()
                 for r, _, _ in FACE[curve])
    assert inside >= 0.5 * peak


def test_every_entry_the_demo_head_can_show_has_a_direction_test(head):
    rig = head[1]
    shown = {n for _, n, _ in default_mapping().entries() if _shown(rig, n)}
    # eyeWide / AU05 drive eye_blink below 0, which the demo head's blink (0..1) cannot show
    assert shown - set(FACE) <= {"eyeWideLeft", "eyeWideRight", "AU05"}, shown - set(FACE)


def test_every_control_the_table_names_is_a_metahuman_control():
    from dnarig.rigs.synth import synthesize
    mh = set(synthesize("metahuman-head", seed=0).definition.gui_control_names)
    named = {c for _, _, t in default_mapping().entries() for c in t}
    assert named - mh == set()
    assert len([n for g, n, _ in default_mapping().entries() if g == "arkit"]) == 52


def test_later_groups_only_drive_controls_earlier_groups_leave_free():
    from dnarig.anim.mapping import plan_mapping
    gui = ["CTRL_L_eye.tx", "CTRL_L_brow_raiseIn.ty", "CTRL_R_brow_raiseIn.ty", "CTRL_L_nose_nasolabialDeepen.ty",
           "CTRL_R_nose_nasolabialDeepen.ty"]
    # py-feat gives ARKit shapes and AUs: browInnerUp owns the inner brows, AU01 is dropped there,
    # AU11 still drives the nasolabial folds nothing else drives
    plan = plan_mapping(("browInnerUp", "AU01", "AU11", "eyeLookOutLeft", "leftEyeYaw"), gui)
    assert plan.sources == ("browInnerUp", "AU11", "eyeLookOutLeft")
    assert plan.unmapped == ("AU01", "leftEyeYaw")
    # the eye angles drive the eye when no eyeLook shape is in the take
    alone = plan_mapping(("leftEyeYaw",), gui)
    assert alone.controls == ("CTRL_L_eye.tx",) and alone.bipolar == ("leftEyeYaw",)
    np.testing.assert_allclose(alone.matrix, [[-1.667]])


def test_the_same_take_drives_the_demo_head_and_the_synthetic_metahuman_head():
    from pathlib import Path
    from dnarig.exchange import read_take
    from dnarig.rigs.synth import synthesize
    take = read_take(Path(__file__).resolve().parents[1] / "data" / "anim" / "llf_alexdjulin_apfel.csv.gz")
    demo = map_take(take, demo_head())
    mh = map_take(take, synthesize("metahuman-head", seed=0))
    assert demo.frame_count == mh.frame_count == 1927 and demo.fps == 30.0
    assert len(demo.names) == 20 and len(mh.names) == 61
    j = demo.names.index("CTRL_C_jaw.ty")
    np.testing.assert_array_equal(demo.values[:, j], mh.values[:, mh.names.index("CTRL_C_jaw.ty")])
    assert demo.values[:, j].max() > 0.9 and demo.values[:, j].min() >= 0.0  # apfel opens the jaw to 0.97


# What each source curve is, as the MetaHuman expressions (raw controls, ``CTRL_expressions.*``)
# it must drive: written from Apple's ARKit blend-shape descriptions and the FACS action units,
# sides as the subject sees them (ARKit "Left" = MetaHuman L), not from the mapping table.
def _both(*names):
    return [f"{n}{s}" for n in names for s in "LR"]


EXPRESSIONS = {
    **{f"{a}{side}": [f"{e}{side[0]}"] for side in ("Left", "Right") for a, e in (
        ("eyeBlink", "eyeBlink"), ("eyeWide", "eyeWiden"), ("eyeSquint", "eyeSquintInner"),
        ("eyeLookUp", "eyeLookUp"), ("eyeLookDown", "eyeLookDown"), ("browDown", "browDown"),
        ("browOuterUp", "browRaiseOuter"), ("cheekSquint", "eyeCheekRaise"), ("noseSneer", "noseWrinkle"),
        ("mouthSmile", "mouthCornerPull"), ("mouthFrown", "mouthCornerDepress"), ("mouthDimple", "mouthDimple"),
        ("mouthStretch", "mouthStretch"), ("mouthLowerDown", "mouthLowerLipDepress"),
        ("mouthUpperUp", "mouthUpperLipRaise"))},
    "mouthPressLeft": ["mouthPressUL", "mouthPressDL"], "mouthPressRight": ["mouthPressUR", "mouthPressDR"],
    # the left eye looks out to the subject's left, in towards the nose (the subject's right)
    "eyeLookOutLeft": ["eyeLookLeftL"], "eyeLookInLeft": ["eyeLookRightL"],
    "eyeLookOutRight": ["eyeLookRightR"], "eyeLookInRight": ["eyeLookLeftR"],
    "browInnerUp": _both("browRaiseIn"), "cheekPuff": _both("mouthCheekBlow"),
    "jawOpen": ["jawOpen"], "jawForward": ["jawFwd"], "jawLeft": ["jawLeft"], "jawRight": ["jawRight"],
    "mouthLeft": ["mouthLeft"], "mouthRight": ["mouthRight"],
    "mouthClose": _both("mouthLipsTogetherU", "mouthLipsTogetherD"),
    "mouthFunnel": _both("mouthFunnelU", "mouthFunnelD"), "mouthPucker": _both("mouthLipsPurseU", "mouthLipsPurseD"),
    "mouthRollUpper": _both("mouthUpperLipRollIn"), "mouthRollLower": _both("mouthLowerLipRollIn"),
    "mouthShrugUpper": _both("jawChinRaiseU"), "mouthShrugLower": _both("jawChinRaiseD"),
    "tongueOut": ["tongueOut"],
    "AU01": _both("browRaiseIn"), "AU02": _both("browRaiseOuter"), "AU04": _both("browDown"),
    "AU05": _both("eyeWiden"), "AU06": _both("eyeCheekRaise"), "AU07": _both("eyeSquintInner"),
    "AU09": _both("noseWrinkle"), "AU10": _both("mouthUpperLipRaise"), "AU11": _both("noseNasolabialDeepen"),
    "AU12": _both("mouthCornerPull"), "AU14": _both("mouthDimple"), "AU15": _both("mouthCornerDepress"),
    "AU17": _both("jawChinRaiseD"), "AU20": _both("mouthStretch"),
    "AU23": _both("mouthLipsTightenU", "mouthLipsTightenD"), "AU24": _both("mouthPressU", "mouthPressD"),
    "AU25": _both("mouthLowerLipDepress"), "AU26": ["jawOpen"],
    "AU28": _both("mouthUpperLipRollIn", "mouthLowerLipRollIn"), "AU43": _both("eyeBlink"), "AU45": _both("eyeBlink"),
    # Live Link Face eye angles: yaw > 0 turns the eye to the subject's right, pitch > 0 looks down
    "leftEyeYaw": ["eyeLookRightL"], "rightEyeYaw": ["eyeLookRightR"],
    "leftEyePitch": ["eyeLookDownL"], "rightEyePitch": ["eyeLookDownR"],
}


def test_every_entry_drives_the_metahuman_expressions_its_source_names():
    """All entries in one evaluation batch on the synthetic MetaHuman head, whose GUI -> raw table
    has MetaHuman's control names on both sides of each range: each curve alone drives exactly
    the expressions of its ARKit / FACS meaning (sign and side included), and nothing else."""
    from dnarig.rigs.synth import synthesize
    dna = synthesize("metahuman-head", seed=0)
    rig = dnarig.Rig(dna)
    curves = [n for _, n, _ in default_mapping().entries()]
    assert sorted(curves) == sorted(EXPRESSIONS)  # every entry of the table has its expectation
    rows = []
    for curve in curves:
        take = Take((curve,), np.full((2, 1), _value(curve)), [0.0, 1 / 30], [True, True], 30.0)
        rows.append(map_take(take, dna, neutral="none", filter="none").to_controls(rig)[0])
    raw = rig.evaluate(gui=np.stack(rows), raw=rig.rest_raw).raw
    names = [n.split(".", 1)[1] if n.startswith("CTRL_expressions.") else n for n in rig.raw_names]
    for curve, values in zip(curves, raw):
        expected = [names.index(e) for e in EXPRESSIONS[curve]]
        assert (values[expected] > 0.2).all(), (curve, dict(zip(EXPRESSIONS[curve], values[expected])))
        # MetaHuman's GUI -> raw table also drives an expression's "Extreme" form near full range
        moved = [names[k] for k in np.flatnonzero(np.abs(values - rig.rest_raw) > 1e-3)
                 if k not in expected and names[k].replace("Extreme", "") not in EXPRESSIONS[curve]]
        assert not moved, (curve, moved)

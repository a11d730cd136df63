"""GUI and raw controls with MetaHuman names, the GUI->raw table, PSD correctives and the
neural networks of the machine-learned layer."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from dnarig.dna.model import (ConditionalTable, MachineLearnedBehavior, MLOperation, MLTypeData, NeuralNetwork, NeuralNetworkLayer)
from dnarig.rig.stages.ml import activate
from dnarig.rigs.synth.common import F32, U16, U32, _apportion, _lod_mapping, _snake, _unique_names
from dnarig.rigs.synth.dimensions import Dimensions
from dnarig.rigs.synth.skeletons import _driver_names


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
            if k == 1:  # output 0 at rest (zero inputs): the rig stays neutral there
                first = layers[0]
                alpha = F32(first.activation_parameters[0]) if len(first.activation_parameters) else F32(0)
                rest = activate(first.biases, first.activation_function, alpha)
                b = (-(w.astype(np.float64) @ rest.astype(np.float64))).astype(F32)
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

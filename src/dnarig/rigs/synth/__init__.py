"""Seeded synthetic rigs at real MetaHuman scale (``dnarig synth``).

Real MetaHuman DNA files cannot be shipped, so this module builds stand-ins: complete,
valid rigs whose *dimensions* are those of the real ones (controls, PSDs, joints per LOD,
joint-group sizes, blend shapes, animated maps, RBF solvers, twist/swing set-ups, meshes)
while every number in them is made up.

>>> from dnarig.rigs.synth import synthesize, HeadDimensions
>>> dna = synthesize("metahuman-head", seed=1)           # ~8 MB of behavior, < 1 s
>>> dna = synthesize(HeadDimensions(joints=200, joints_per_lod=(150, 120, 90, 60, 30, 20, 12, 8),
...                                 joint_group_rows=600, joint_group_values=60_000))

Presets (:data:`PRESETS`): ``tiny`` and ``small`` exercise every layer (GUI->raw table,
PSDs, joint groups with quaternion-represented joints, blend shapes, animated maps, neural
networks, RBF solvers of every distance method, twist/swing, joint behavior metadata);
``metahuman-head`` has the real head's dimensions, ``metahuman-body`` the body's.

Guarantees: the same ``(dimensions, seed, geometry)`` gives the same bytes; every rig passes
:func:`dnarig.dna.validate` with no problem, survives a write/read round trip unchanged and
evaluates without NaN for raw controls in [0, 1] with unit quaternions on the quaternion
inputs. The behavior does not depend on ``geometry``: that flag only fills the geometry layer
(the definition always names the meshes and their blend shape targets).

Each part of the rig draws from its own random stream (derived from the seed and the part's
name), so changing one dimension leaves the unrelated parts as they were.
"""

from __future__ import annotations

from typing import Union

import numpy as np

from dnarig.dna.model import DNA
from dnarig.rigs.synth.builder import _Builder
from dnarig.rigs.synth.dimensions import (PRESETS, BodyDimensions, Dimensions, HeadDimensions, SmallDimensions,
                                          TinyDimensions, preset_dimensions)

__all__ = ["Dimensions", "TinyDimensions", "SmallDimensions", "HeadDimensions", "BodyDimensions", "PRESETS",
           "preset_dimensions", "synthesize", "describe"]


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


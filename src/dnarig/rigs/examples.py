"""Small rigs built in code, for a first look and for tests of the writer.

:func:`two_joint_rig` is the worked example of the specification (``spec/README.md``): two
GUI and two raw controls, two PSDs, a jaw joint driven by one joint group, two blend shape
channels and one animated map over two LODs. Written as a fresh 2.8 DNA it is exactly the
881-byte file listed there.
"""

from __future__ import annotations

import numpy as np

from dnarig.dna.model import (DNA, Behavior, ConditionalTable, Definition, Descriptor, Geometry, JointBehaviorMetadata,
                    JointGroup, LODMapping, MachineLearnedBehavior, RBFBehavior, TwistSwingBehavior)


def _u16(*v: int) -> np.ndarray:
    return np.array(v, np.uint16)


def _f32(*v: float) -> np.ndarray:
    return np.array(v, np.float32)


def two_joint_rig() -> DNA:
    """The specification's worked example: a root and a jaw joint, 2 LODs, cm and degrees."""
    descriptor = Descriptor(name="tiny", archetype=5, gender=2, age=30, metadata=[("k", "v")],
                            translation_unit=0, rotation_unit=0, coordinate_system=(1, 2, 4), lod_count=2,
                            db_max_lod=0, db_complexity="A", db_name="db")
    definition = Definition(
        lod_joint_mapping=LODMapping(_u16(0, 0), [_u16(0, 1)]),
        lod_blend_shape_mapping=LODMapping(_u16(0, 1), [_u16(0, 1), _u16(0)]),
        lod_animated_map_mapping=LODMapping(_u16(0, 0), [_u16(0)]),
        lod_mesh_mapping=LODMapping(_u16(0, 0), [_u16()]),
        gui_control_names=["g0", "g1"], raw_control_names=["r0", "r1"], joint_names=["root", "jaw"],
        blend_shape_channel_names=["bs0", "bs1"], animated_map_names=["am0"], mesh_names=[],
        joint_hierarchy=_u16(0, 0),
        neutral_joint_translations=np.array([[0, 0, 0], [0, 10, 2]], np.float32),
        neutral_joint_rotations=np.zeros((2, 3), np.float32),
    )
    behavior = Behavior(
        psd_count=2,
        gui_to_raw=ConditionalTable(_u16(0, 1), _u16(0, 1), _f32(0, 0), _f32(1, 1), _f32(1, 1), _f32(0.2, 0.4)),
        psd_rows=_u16(2, 2, 3, 3), psd_columns=_u16(0, 1, 0, 1), psd_values=_f32(4, 3, 0.5, 2),
        joint_row_count=18, joint_column_count=4,
        joint_groups=[JointGroup(lods=_u16(3, 1), input_indices=_u16(0, 2, 3), output_indices=_u16(12, 10, 14),
                                 values=_f32(20, 0, 10, -1, 0.5, 0, 0, -6, 0), joint_indices=_u16(1))],
        blend_shape_lods=_u16(2, 1), blend_shape_input_indices=_u16(0, 2), blend_shape_output_indices=_u16(0, 1),
        animated_map_lods=_u16(2, 1),
        animated_maps=ConditionalTable(_u16(3, 1), _u16(0, 0), _f32(0, 0), _f32(1, 1), _f32(2, 1), _f32(0.1, 0)),
    )
    return DNA(descriptor=descriptor, definition=definition, behavior=behavior, geometry=Geometry(),
               ml=MachineLearnedBehavior(), rbf=RBFBehavior(), twist_swing=TwistSwingBehavior(),
               joint_behavior_metadata=JointBehaviorMetadata())

"""What every stage shares: the rig's index spaces and the per-evaluation buffers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from dnarig.dna.model import DNA

F32 = np.float32


@dataclass(frozen=True)
class Layout:
    """Sizes and conventions of a compiled rig.

    The control vector is ``[raw (R) | psd (P) | ml (M) | rbf pose controls (Q)]``; joint
    outputs hold ``attributes`` values per joint (9 Euler, 10 quaternion).
    """

    raw: int
    psd: int
    ml: int
    rbf: int
    joints: int
    blend_shapes: int
    animated_maps: int
    lod_count: int
    quaternion: bool  # rotation output as quaternions (10 attributes per joint)
    degrees: bool  # the DNA's rotation unit
    rotation_sequence: int
    rotation_sign: tuple

    @property
    def controls(self) -> int:
        return self.raw + self.psd + self.ml + self.rbf

    @property
    def attributes(self) -> int:
        return 10 if self.quaternion else 9

    @property
    def psd_offset(self) -> int:
        return self.raw

    @property
    def ml_offset(self) -> int:
        return self.raw + self.psd

    @property
    def rbf_offset(self) -> int:
        return self.raw + self.psd + self.ml

    @classmethod
    def of(cls, dna: DNA, quaternion: bool) -> "Layout":
        d, dfn = dna.descriptor, dna.definition
        return cls(raw=dna.raw_control_count, psd=dna.psd_count, ml=dna.ml_control_count,
                   rbf=dna.rbf_pose_control_count, joints=len(dfn.joint_names) if dfn else 0,
                   blend_shapes=len(dfn.blend_shape_channel_names) if dfn else 0,
                   animated_maps=len(dfn.animated_map_names) if dfn else 0, lod_count=d.lod_count,
                   quaternion=quaternion, degrees=d.rotation_unit == 0, rotation_sequence=d.rotation_sequence,
                   rotation_sign=tuple(int(s) for s in d.rotation_sign))

    def output_attribute(self, index9: np.ndarray) -> np.ndarray:
        """A ``joint * 9 + a`` index in this layout's numbering (``a >= 6`` shifts by one
        with quaternions: ``tx ty tz qx qy qz qw sx sy sz``)."""
        index9 = np.asarray(index9, np.intp)
        if not self.quaternion:
            return index9
        joint, a = np.divmod(index9, 9)
        return joint * 10 + a + (a >= 6)


@dataclass
class Frame:
    """The buffers of one evaluation over ``N`` frames (all float32, frame-major)."""

    controls: np.ndarray  # (N, R + P + M + Q)
    joints: np.ndarray  # (N, joints * attributes); (N, 0) when joints are not loaded
    blend_shapes: np.ndarray  # (N, channels)
    animated_maps: np.ndarray  # (N, maps)
    ml_work: Optional[np.ndarray] = None  # (N, MLNetworks.work_width) float32 ML operation buffers (stateful, 8.3)
    joints_at_rest: bool = False  # ``joints`` already hold the reset state (a fresh frame): no reset needed

    @property
    def count(self) -> int:
        return self.controls.shape[0]


def pack(head: list, ints: list, floats: list) -> tuple[np.ndarray, np.ndarray]:
    """A stage's compiled form ``(ints, floats)``, both read-only: the int64 ``head`` then each
    of ``ints`` flattened, one after another, and each of ``floats`` flattened as float32."""
    packed = (np.concatenate([np.asarray(head, np.int64)] + [np.asarray(a, np.int64).reshape(-1) for a in ints]),
              np.concatenate([np.zeros(0, F32)] + [np.asarray(a, F32).reshape(-1) for a in floats]))
    for a in packed:
        a.flags.writeable = False
    return packed

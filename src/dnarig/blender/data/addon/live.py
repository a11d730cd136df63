"""Live evaluation: when the board or the frame changes, run the rig and write its outputs.

The rig is evaluated *before* Blender evaluates the scene, so one depsgraph evaluation shows
the new pose (a handler that writes after the evaluation, in a ``_post`` handler, makes Blender
evaluate everything it tagged a second time). Handlers that Blender also runs headless:

* ``depsgraph_update_pre``: something was tagged (a slider dragged in the UI, or from Python a
  property set followed by ``update_tag()`` and ``view_layer.update()``, since Blender does not
  tag an object when a custom property is assigned from Python); the board is read as it is.
* ``frame_change_pre``: the frame changed (``scene.frame_set()``, playback, scrubbing); Blender
  has not evaluated the board's animation yet, so the board is read from its own F-curves at
  the new frame.
* ``frame_change_post`` and ``depsgraph_update_post``: a check that the board Blender evaluated
  is the one written (it differs only when something the F-curves do not say drives the
  board, e.g. drivers or NLA strips on it); if not, it is written again, and Blender
  evaluates once more.

Each compares the board with the values it last evaluated and, when they differ, evaluates the
rig once, writes the pose of the bones the rig drives (``foreach_set``, all bones in one call
per channel), the blend-shape weights and animated maps as two array properties of the
armature, and tags the armature; drivers carry the arrays to the shape keys and map properties
in the same evaluation, so no Key is ever copied.
"""

from __future__ import annotations

import json
from typing import Optional

import bpy
import numpy as np
from bpy.app.handlers import persistent

import dnarig
from dnarig.blender.binding import BlenderRig
from dnarig.blender.names import NameMap

from .build import ANIMATED_MAPS, BLEND_SHAPES, LOD, SOURCE

#: armature object name -> its live state (rebuilt after a file load or an import)
_LIVE: dict = {}


class LiveRig:
    """What one imported armature needs per update."""

    def __init__(self, ob, dna=None, rig=None) -> None:
        dna = dna if dna is not None else dnarig.read(ob[SOURCE])
        self.rig = rig if rig is not None else dnarig.Rig(dna)
        names = NameMap(dna.definition.joint_names, "joint", warn=False)
        index = {n: i for i, n in enumerate(names.blender)}
        order = [index[pb.name] for pb in ob.pose.bones]
        self.binding = BlenderRig(self.rig, int(ob[LOD]), order)
        self.gui_names = list(self.rig.gui_names)
        #: the board F-curve data path of each control -> its column
        self.column = {f'["{n}"]': g for g, n in enumerate(self.gui_names)}
        self.last = None
        self.pointer = ob.as_pointer()
        #: the driven bones' channels last written (Blender's bone order) and the joint deltas
        #: they came from; an update recomputes only the bones whose deltas changed
        self.pose = PoseBuffers(len(order))
        self.joints: Optional[np.ndarray] = None

    def board(self, ob, frame: Optional[float] = None) -> np.ndarray:
        """``(G,)`` float32: the board as it is, or (``frame``) with every control that has an
        F-curve in the armature's action evaluated at that frame."""
        gui = np.array([ob[n] for n in self.gui_names], np.float32)
        if frame is not None:
            for g, fc in board_curves(ob, self.column):
                gui[g] = fc.evaluate(frame)
        return gui

    def sync(self, ob, force: bool = False, frame: Optional[float] = None) -> bool:
        """Evaluate and write when the board (at ``frame``: see :meth:`board`) changed from the
        last one written (or ``force``); returns whether it wrote."""
        gui = self.board(ob, frame)
        if not force and self.last is not None and np.array_equal(gui, self.last):
            return False
        self.last = gui
        out = self.binding.evaluate(gui)
        joints = np.array(out.joints)
        order = self.binding.bone_order
        moved = self.binding.driven.copy()
        if self.joints is not None and not force:
            moved &= np.any(joints[order] != self.joints[order], axis=-1)
        self.joints = joints
        if moved.any():
            self.pose.update(self.binding, joints, np.flatnonzero(moved))
        self.pose.write(ob, self.binding.driven)
        ob[BLEND_SHAPES] = _finite(out.blend_shapes)
        ob[ANIMATED_MAPS] = _finite(out.animated_maps)
        ob.update_tag()
        return True


def _finite(values: np.ndarray) -> np.ndarray:
    """Float32 values with non-finite entries as 0 (an empty array as one 0: Blender needs one)."""
    v = np.where(np.isfinite(values), values, 0).astype(np.float32)
    return v if v.size else np.zeros(1, np.float32)


class PoseBuffers:
    """Pose-bone channels of ``n`` bones in Blender's bone order: ``values`` (channel name ->
    ``(n, 3|4)`` float32, the rig's last values of the driven bones) and flat scratch buffers
    for ``foreach_get``/``foreach_set`` of the whole armature."""

    def __init__(self, n: int) -> None:
        self.values = {"location": np.zeros((n, 3), np.float32), "rotation_quaternion": np.zeros((n, 4), np.float32),
                       "scale": np.ones((n, 3), np.float32)}
        self.scratch = {attr: np.zeros(v.size, np.float32) for attr, v in self.values.items()}

    def update(self, binding: BlenderRig, joints: np.ndarray, bones: np.ndarray) -> None:
        """Recompute the channels of ``bones`` (positions in Blender's order) from joint deltas
        ``(J, 9|10)``."""
        for values, new in zip(self.values.values(), binding.pose(joints, bones)):
            values[bones] = new

    def write(self, ob, driven: np.ndarray) -> None:
        """Set the ``driven`` bones of armature ``ob`` to the buffered channels, keeping the others
        (one ``foreach_get`` and one ``foreach_set`` per channel for all bones)."""
        bones = ob.pose.bones
        for attr, values in self.values.items():
            buf = self.scratch[attr]
            bones.foreach_get(attr, buf)
            buf.reshape(values.shape)[driven] = values[driven]
            bones.foreach_set(attr, buf)


def board_curves(ob, column: dict):
    """``[(control column, F-curve), ...]`` of the board controls keyed in the action of ``ob``
    (``column``: F-curve data path -> column); muted curves left out."""
    ad = ob.animation_data
    action = ad.action if ad is not None else None
    if action is None:
        return []
    if hasattr(action, "layers"):  # Blender 4.4+: slotted actions
        slot = ad.action_slot
        bags = [strip.channelbag(slot) for layer in action.layers for strip in layer.strips] if slot else []
        curves = [fc for bag in bags if bag is not None for fc in bag.fcurves]
    else:
        curves = list(action.fcurves)
    return [(column[fc.data_path], fc) for fc in curves if fc.data_path in column and not fc.mute]


def live(ob, dna=None, rig=None):
    """The live state of armature ``ob`` (made on first use; ``dna``/``rig`` skip the reading)."""
    state = _LIVE.get(ob.name)
    if state is None or state.pointer != ob.as_pointer() or dna is not None:
        state = LiveRig(ob, dna, rig)
        _LIVE[ob.name] = state
    return state


def _rigs(scene):
    return [ob for ob in scene.objects if ob.type == "ARMATURE" and SOURCE in ob and LOD in ob]


_FAILED: set = set()


def _sync_scene(scene, frame: Optional[float] = None) -> None:
    for ob in _rigs(scene):
        if ob.name in _FAILED or ob.get("dnarig_baked"):
            continue
        try:
            live(ob).sync(ob, frame=frame)
        except (OSError, dnarig.DNAError) as e:  # the DNA moved or broke: say it once, keep Blender going
            _FAILED.add(ob.name)
            print(f"dnarig: {ob.name}: cannot evaluate: {e}")


@persistent
def before_frame_change(scene, depsgraph=None) -> None:
    _sync_scene(scene, frame=scene.frame_current + scene.frame_subframe)


@persistent
def before_depsgraph_update(scene, depsgraph=None) -> None:
    _sync_scene(scene)


@persistent
def after_update(scene, depsgraph=None) -> None:
    _sync_scene(scene)


@persistent
def on_load(*_args) -> None:
    _LIVE.clear()
    _FAILED.clear()


HANDLERS = ((bpy.app.handlers.frame_change_pre, before_frame_change),
            (bpy.app.handlers.depsgraph_update_pre, before_depsgraph_update),
            (bpy.app.handlers.frame_change_post, after_update),
            (bpy.app.handlers.depsgraph_update_post, after_update),
            (bpy.app.handlers.load_post, on_load))


def register() -> None:
    for handlers, fn in HANDLERS:
        if fn not in handlers:
            handlers.append(fn)


def unregister() -> None:
    for handlers, fn in HANDLERS:
        if fn in handlers:
            handlers.remove(fn)
    _LIVE.clear()


def name_map(ob) -> dict:
    """The armature's map of shortened Blender names to DNA names."""
    return json.loads(ob.get("dnarig_name_map", "{}"))

"""Live evaluation: when the board or the frame changes, run the rig and write its outputs.

Two handlers run it, both of which Blender also runs headless: ``frame_change_post`` (after
the board's animation is evaluated: ``scene.frame_set()``, playback, scrubbing) and
``depsgraph_update_post`` (after any update: a slider dragged in the UI, or from Python a
property set followed by ``update_tag()`` and ``view_layer.update()``, since Blender does not
tag an object when a custom property is assigned from Python). Each compares the board with
the values it last evaluated and, when they differ, evaluates the rig once, writes the pose
of the bones the rig drives (``foreach_set``, all bones in one call per channel), the
blend-shape weights and animated maps as two array properties of the armature, and tags the
armature; drivers carry the arrays to the shape keys and map properties in the same update
(Blender evaluates again what a handler tags), so no Key is ever copied.
"""

from __future__ import annotations

import json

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
        self.last = None
        self.pointer = ob.as_pointer()
        n = len(order)
        self.loc, self.quat, self.scale = (np.zeros(n * 3, np.float32), np.zeros(n * 4, np.float32),
                                           np.zeros(n * 3, np.float32))

    def board(self, ob) -> np.ndarray:
        return np.array([ob[n] for n in self.gui_names], np.float32)

    def sync(self, ob, force: bool = False) -> bool:
        """Evaluate and write when the board changed (or ``force``); returns whether it wrote."""
        gui = self.board(ob)
        if not force and self.last is not None and np.array_equal(gui, self.last):
            return False
        self.last = gui
        out = self.binding.evaluate(gui)
        write_pose(ob, self.binding, out.joints, self)
        ob[BLEND_SHAPES] = _finite(out.blend_shapes)
        ob[ANIMATED_MAPS] = _finite(out.animated_maps)
        ob.update_tag()
        return True


def _finite(values: np.ndarray) -> np.ndarray:
    """Float32 values with non-finite entries as 0 (an empty array as one 0: Blender needs one)."""
    v = np.where(np.isfinite(values), values, 0).astype(np.float32)
    return v if v.size else np.zeros(1, np.float32)


def write_pose(ob, binding: BlenderRig, joints: np.ndarray, buffers) -> None:
    """Set the pose bones the rig drives from joint deltas ``(J, 9|10)``, keeping the others."""
    loc, quat, scale = binding.pose(joints)
    bones = ob.pose.bones
    driven = binding.driven
    for attr, value, buf, width in (("location", loc, buffers.loc, 3), ("rotation_quaternion", quat, buffers.quat, 4),
                                    ("scale", scale, buffers.scale, 3)):
        bones.foreach_get(attr, buf)
        view = buf.reshape(-1, width)
        view[driven] = value[driven]
        bones.foreach_set(attr, buf)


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


def _sync_scene(scene) -> None:
    for ob in _rigs(scene):
        if ob.name in _FAILED or ob.get("dnarig_baked"):
            continue
        try:
            live(ob).sync(ob)
        except (OSError, dnarig.DNAError) as e:  # the DNA moved or broke: say it once, keep Blender going
            _FAILED.add(ob.name)
            print(f"dnarig: {ob.name}: cannot evaluate: {e}")


@persistent
def on_frame_change(scene, depsgraph=None) -> None:
    _sync_scene(scene)


@persistent
def on_depsgraph_update(scene, depsgraph=None) -> None:
    _sync_scene(scene)


@persistent
def on_load(*_args) -> None:
    _LIVE.clear()
    _FAILED.clear()


HANDLERS = ((bpy.app.handlers.frame_change_post, on_frame_change),
            (bpy.app.handlers.depsgraph_update_post, on_depsgraph_update),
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

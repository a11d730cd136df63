"""Animation on the board: a clip keyed onto the board properties, and the board baked to a
bone-and-shape-key action that plays and exports without dnarig."""

from __future__ import annotations

import bpy
import numpy as np

from .build import ANIMATED_MAPS, BLEND_SHAPES
from .live import board_curves, live

_LINEAR = 1  # KeyframePoint.interpolation "LINEAR" (its enum value, for foreach_set)


def _action(owner, name: str, shared=None):
    """The action of ``owner`` (made as ``name`` when it has none). With ``shared`` and slotted
    actions (Blender 4.4+), ``owner`` gets that action instead, in a slot of its own."""
    owner.animation_data_create()
    if shared is not None and hasattr(shared, "slots"):
        owner.animation_data.action = shared
    elif owner.animation_data.action is None:
        owner.animation_data.action = bpy.data.actions.new(name)
    return owner.animation_data.action


def _fcurve(action, owner, path: str, index: int = 0):
    if hasattr(action, "fcurve_ensure_for_datablock"):  # Blender 4.4+: slotted actions
        return action.fcurve_ensure_for_datablock(owner, path, index=index)
    return action.fcurves.find(path, index=index) or action.fcurves.new(path, index=index)


def _key(fc, frames: np.ndarray, values: np.ndarray) -> None:
    """Replace ``fc``'s keys with linear keys ``(frames, values)``."""
    points = fc.keyframe_points
    points.clear()
    points.add(len(frames))
    points.foreach_set("co", np.stack([frames, values], 1).astype(np.float32).ravel())
    points.foreach_set("interpolation", np.full(len(frames), _LINEAR, np.int32))
    fc.update()


def scene_fps(scene) -> float:
    return scene.render.fps / scene.render.fps_base


#: a raw value the GUI reproduces within this is reached (float32 rounding of the mapping)
RAW_TOLERANCE = 1e-5


def gui_of_raw(rig, clip):
    """A raw clip as GUI controls, where the DNA allows: the GUI values that reproduce it
    (:meth:`dnarig.Rig.raw_to_gui`, the raw controls the clip does not name at rest), keeping the
    controls that drive one of the clip's raw controls. Returns ``(gui clip, names of the
    clip's raw controls the GUI does not reproduce within RAW_TOLERANCE at some frame)``."""
    from dnarig.anim.clip import Clip
    index = {n: i for i, n in enumerate(rig.raw_names)}
    unknown = [n for n in clip.names if n not in index]
    if unknown:
        raise KeyError(f"{len(unknown)} raw control(s) the DNA does not have: {', '.join(unknown[:5])}")
    columns = np.array([index[n] for n in clip.names], np.intp)
    raw = np.tile(rig.rest_raw, (clip.frame_count, 1))
    raw[:, columns] = clip.values
    gui = rig.raw_to_gui(raw)
    table = rig.gui_to_raw_table
    driving = np.unique(np.asarray(table.inputs)[np.isin(np.asarray(table.outputs), columns)])
    back = rig.gui_to_raw(gui)[:, columns]
    missed = [clip.names[k] for k in np.flatnonzero(np.abs(back - clip.values).max(axis=0) > RAW_TOLERANCE)]
    if not len(driving):
        raise ValueError("no GUI control of this DNA drives the clip's raw controls")
    return Clip(clip.fps, [rig.gui_names[g] for g in driving], gui[:, driving], kind="gui"), missed


def raw_of_board(ob, frame_start: int, frame_end: int):
    """The board of armature ``ob`` over ``frame_start..frame_end`` as a raw clip at the scene's
    frame rate: every raw control the GUI drives (:meth:`dnarig.Rig.gui_to_raw`)."""
    from dnarig.anim.clip import Clip
    rig = live(ob).rig
    frames = np.arange(frame_start, frame_end + 1, dtype=np.float64)
    raw = rig.gui_to_raw(board_over(ob, frames))
    driven = np.unique(np.asarray(rig.gui_to_raw_table.outputs))
    return Clip(scene_fps(bpy.context.scene), [rig.raw_names[r] for r in driven], raw[:, driven], kind="raw")


def key_clip(ob, clip, frame_start: float, offset: float = 0.0) -> tuple[float, float]:
    """Key ``clip`` onto the board of armature ``ob``: clip time ``t`` lands on scene frame
    ``frame_start + (t + offset) * fps`` (the scene's frame rate); returns the first and last
    frame keyed. A raw clip goes through :func:`gui_of_raw` (ValueError when the GUI does not
    reproduce all of it)."""
    state = live(ob)
    if clip.kind != "gui":
        clip, missed = gui_of_raw(state.rig, clip)
        if missed:
            raise ValueError(f"the GUI of this DNA does not reproduce {len(missed)} of the clip's raw controls: "
                             f"{', '.join(missed[:5])}")
    unknown = [n for n in clip.names if n not in ob or n not in state.gui_names]
    if unknown:
        raise KeyError(f"{len(unknown)} clip control(s) the board does not have: {', '.join(unknown[:5])}")
    frames = frame_start + (clip.times.astype(np.float64) + offset) * scene_fps(bpy.context.scene)
    action = _action(ob, f"{ob.name} board")
    for k, name in enumerate(clip.names):
        _key(_fcurve(action, ob, f'["{name}"]'), frames, clip.values[:, k])
    return float(frames[0]), float(frames[-1])


def board_over(ob, frames: np.ndarray) -> np.ndarray:
    """The board's values ``(F, G)`` at ``frames``, from its F-curves (else its current values)."""
    state = live(ob)
    gui = np.tile(state.board(ob), (len(frames), 1))
    for g, fc in board_curves(ob, state.column):
        gui[:, g] = [fc.evaluate(float(f)) for f in frames]
    return gui


def bake(ob, frame_start: int, frame_end: int) -> int:
    """Bake the board of armature ``ob`` over ``frame_start..frame_end`` into keys on the bones
    the rig drives (location, quaternion, scale; other bones such as the head and neck keep
    their own keys) and on every shape key (in the same action: one glTF animation), then drop
    the live link (drivers and updates) so the result plays and exports on its own. Returns
    the number of frames."""
    state = live(ob)
    frames = np.arange(frame_start, frame_end + 1, dtype=np.float64)
    out = state.binding.evaluate(board_over(ob, frames))
    loc, quat, scale = state.binding.pose(out.joints)
    action = _action(ob, f"{ob.name} board")
    bones = ob.pose.bones
    for b in np.flatnonzero(state.binding.driven):
        name = bones[int(b)].name
        for attr, values in (("location", loc), ("rotation_quaternion", quat), ("scale", scale)):
            for i in range(values.shape[-1]):
                _key(_fcurve(action, ob, f'pose.bones["{name}"].{attr}', i), frames, values[:, b, i])
    weights = np.where(np.isfinite(out.blend_shapes), out.blend_shapes, 0)
    for child in ob.children:
        key = child.data.shape_keys if child.type == "MESH" else None
        if child.animation_data is not None:  # animated-map drivers
            for fc in list(child.animation_data.drivers):
                child.driver_remove(fc.data_path)
        if key is None:
            continue
        channels = [_driver_channel(key, fc) for fc in key.animation_data.drivers] if key.animation_data else []
        for fc in list(key.animation_data.drivers) if key.animation_data else []:
            key.driver_remove(fc.data_path)
        # in the bones' action (a slot per Key): Blender's glTF export (Actions mode) writes
        # one action as one animation, and its import makes only the first animation active
        key_action = _action(key, f"{child.name} shape keys", shared=action)
        for path, c in channels:
            _key(_fcurve(key_action, key, path), frames, weights[:, c])
    ob["dnarig_baked"] = True
    return len(frames)


def _driver_channel(key, fc) -> tuple[str, int]:
    """The keyed path (by name, as exporters expect) of a shape-key driver's key block, and the
    blend-shape channel its variable reads."""
    path = fc.driver.variables[0].targets[0].data_path  # '["dnarig_blend_shapes"][c]'
    assert path.startswith(f'["{BLEND_SHAPES}"]')
    block = key.path_resolve(fc.data_path.rsplit(".", 1)[0])  # 'key_blocks[i]' (drivers use indices: fast)
    return f'key_blocks["{block.name}"].value', int(path.rsplit("[", 1)[1].rstrip("]"))


__all__ = ["key_clip", "bake", "board_over", "scene_fps", "gui_of_raw", "raw_of_board", "ANIMATED_MAPS"]

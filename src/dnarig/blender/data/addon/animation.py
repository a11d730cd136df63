"""Animation on the board: a clip keyed onto the board properties, and the board baked to a
bone-and-shape-key action that plays and exports without dnarig."""

from __future__ import annotations

import bpy
import numpy as np

from .build import ANIMATED_MAPS, BLEND_SHAPES
from .live import live

_LINEAR = 1  # KeyframePoint.interpolation "LINEAR" (its enum value, for foreach_set)


def _action(owner, name: str):
    owner.animation_data_create()
    if owner.animation_data.action is None:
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


def key_clip(ob, clip, frame_start: float, offset: float = 0.0) -> tuple[float, float]:
    """Key ``clip`` (GUI controls) onto the board of armature ``ob``: clip time ``t`` lands on
    scene frame ``frame_start + (t + offset) * fps`` (the scene's frame rate); returns the
    first and last frame keyed."""
    if clip.kind != "gui":
        raise ValueError("only GUI clips go on the board (a raw clip has no board controls)")
    state = live(ob)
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
    action = ob.animation_data.action if ob.animation_data else None
    if action is not None:
        for g, name in enumerate(state.gui_names):
            fc = _find(action, ob, f'["{name}"]')
            if fc is not None:
                gui[:, g] = [fc.evaluate(float(f)) for f in frames]
    return gui


def _find(action, owner, path: str):
    if hasattr(action, "fcurve_ensure_for_datablock"):
        for slot_bag in _channelbags(action, owner):
            fc = slot_bag.fcurves.find(path)
            if fc is not None:
                return fc
        return None
    return action.fcurves.find(path)


def _channelbags(action, owner):
    slot = owner.animation_data.action_slot if owner.animation_data else None
    for layer in action.layers:
        for strip in layer.strips:
            bag = strip.channelbag(slot) if slot is not None else None
            if bag is not None:
                yield bag


def bake(ob, frame_start: int, frame_end: int) -> int:
    """Bake the board of armature ``ob`` over ``frame_start..frame_end`` into keys on the bones
    the rig drives (location, quaternion, scale; other bones such as the head and neck keep
    their own keys) and on every shape key, then drop the live link (drivers and updates) so
    the result plays and exports on its own. Returns the number of frames."""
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
        key_action = _action(key, f"{child.name} shape keys")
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


__all__ = ["key_clip", "bake", "board_over", "scene_fps", "ANIMATED_MAPS"]

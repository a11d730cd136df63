"""dnarig for Blender: MetaHuman DNA as a live rig with its face board.

File > Import > MetaHuman DNA (``bpy.ops.import_scene.metahuman_dna(filepath=..., lod=0)``)
builds the armature, the meshes of the LOD with their shape keys and a face board of custom
properties on the armature (one per GUI control, sidebar tab "DNA"); changing a control or the
frame evaluates the rig (see ``live``). ``bpy.ops.dnarig.key_clip`` keys a clip onto the board (``key_take``: a
performance take mapped to the DNA, ``key_timeline``: a mixed timeline, ``key_lipsync``: lip
sync of phone or viseme timings),
``bpy.ops.dnarig.bake`` bakes it to bone and shape-key keys (``bake_raw``: to a
raw-control clip; a raw clip keys back onto the board through the DNA's raw-to-GUI mapping), ``bpy.ops.export_scene.metahuman_dna``
writes the edited neutral mesh and joints back to a DNA.
"""

from __future__ import annotations

import json

import bpy
from bpy.props import BoolProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from . import animation, live, writeback
from .build import LOD, REGIONS, SOURCE, import_dna


def _rig_of(context):
    ob = context.active_object
    while ob is not None and not (ob.type == "ARMATURE" and SOURCE in ob):
        ob = ob.parent
    return ob


class IMPORT_SCENE_OT_metahuman_dna(bpy.types.Operator, ImportHelper):
    """Import a MetaHuman DNA as a live rig with its face board"""
    bl_idname = "import_scene.metahuman_dna"
    bl_label = "Import MetaHuman DNA"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".dna"
    filter_glob: StringProperty(default="*.dna;*.json", options={"HIDDEN"})
    lod: IntProperty(name="LOD", description="Level of detail to import", default=0, min=0)
    custom_normals: BoolProperty(name="DNA normals", default=True,
                                 description="Use the DNA's normals as custom normals (slower live updates)")
    all_joints: BoolProperty(name="All joints", default=False,
                             description="One bone per DNA joint (else only the joints the LOD needs)")

    def execute(self, context):
        import warnings

        import dnarig
        from dnarig.errors import DNAError, DNAWarning
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", DNAWarning)
                dna = dnarig.read(self.filepath)
                rig = dnarig.Rig(dna)
                lod = min(self.lod, max(rig.layout.lod_count - 1, 0))
                ob = import_dna(dna, rig, self.filepath, lod, self.custom_normals, all_joints=self.all_joints)
        except (OSError, DNAError) as e:
            self.report({"ERROR"}, f"{self.filepath}: {e}")
            return {"CANCELLED"}
        for w in caught:
            self.report({"WARNING"}, str(w.message))
        live.live(ob, dna, rig).sync(ob, force=True)
        context.view_layer.update()
        return {"FINISHED"}


class _KeyOnBoard(ImportHelper):
    """What the operators that key animation onto the face board share: a file, where its time
    0 lands (``frame_start``) and an offset in seconds (a timecode offset)."""
    bl_options = {"REGISTER", "UNDO"}
    frame_start: FloatProperty(name="Start frame", default=1.0, description="Scene frame of the clip's time 0")
    offset: FloatProperty(name="Timecode offset (s)", default=0.0, description="Seconds added to the clip's times")

    @classmethod
    def poll(cls, context):
        return _rig_of(context) is not None

    def clip(self, ob):
        """The GUI clip to key for armature ``ob`` and the seconds to add to its times."""
        raise NotImplementedError

    def execute(self, context):
        from dnarig.errors import DNAError
        ob = _rig_of(context)
        try:
            clip, shift = self.clip(ob)
            first, last = animation.key_clip(ob, clip, self.frame_start, self.offset + shift)
        except (OSError, DNAError, KeyError, ValueError) as e:
            self.report({"ERROR"}, f"{self.filepath}: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"keyed frames {first:g} to {last:g}")
        return {"FINISHED"}


class DNARIG_OT_key_clip(_KeyOnBoard, bpy.types.Operator):
    """Key a clip (CSV or JSON of GUI controls, e.g. what dnarig lipsync or dnarig mix write) onto the face board"""
    bl_idname = "dnarig.key_clip"
    bl_label = "Key Clip on Face Board"
    filter_glob: StringProperty(default="*.csv;*.json", options={"HIDDEN"})

    def clip(self, ob):
        from dnarig.exchange.clip_files import read_clip
        return read_clip(self.filepath), 0.0


class DNARIG_OT_key_take(_KeyOnBoard, bpy.types.Operator):
    """Key a performance take (Live Link Face, ARKit, Audio2Face, OpenFace, py-feat: what dnarig take reads),
mapped to this DNA's controls, onto the face board"""
    bl_idname = "dnarig.key_take"
    bl_label = "Key Take on Face Board"
    filter_glob: StringProperty(default="*.csv;*.json;*.gz;*.gesichter", options={"HIDDEN"})
    format: StringProperty(name="Format", default="auto", description="Take format (auto: sniffed)")
    use_timecode: BoolProperty(name="Use the take's timecode", default=False,
                               description="Place the take at its own start timecode (seconds) plus the offset")
    neutral: StringProperty(name="Neutral", default="auto", description="auto, none or a frame number")
    filter: StringProperty(name="Filter", default="one-euro", description="one-euro, savgol or none")

    def clip(self, ob):
        from dnarig.anim.mapping import map_take
        from dnarig.exchange.takes import read_take
        take = read_take(self.filepath, self.format)
        neutral = int(self.neutral) if self.neutral.isdigit() else self.neutral
        clip = map_take(take, live.live(ob).rig, neutral=neutral, filter=self.filter)
        return clip, float(take.meta.get("timecode_start", 0.0)) if self.use_timecode else 0.0


class DNARIG_OT_key_timeline(_KeyOnBoard, bpy.types.Operator):
    """Mix a timeline (JSON of clip, procedural and reaction layers: what dnarig mix reads) on this rig and key it
onto the face board"""
    bl_idname = "dnarig.key_timeline"
    bl_label = "Key Timeline on Face Board"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def clip(self, ob):
        from dnarig.anim.mix import Timeline
        from dnarig.exchange.timeline_files import read_timeline
        return Timeline(live.live(ob).rig, read_timeline(self.filepath), lod=int(ob[LOD])).bake(), 0.0


class DNARIG_OT_key_lipsync(_KeyOnBoard, bpy.types.Operator):
    """Lip-sync phone or viseme timings (JSON, what a TTS engine or dnarig lipsync --visemes-out give) and key the
result onto the face board"""
    bl_idname = "dnarig.key_lipsync"
    bl_label = "Key Lip Sync on Face Board"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    fps: FloatProperty(name="Clip fps", default=60.0, min=1.0, description="Frame rate of the lip-sync clip")

    def clip(self, ob):
        from dnarig.anim.lipsync import lipsync_from_timings
        from dnarig.exchange.timing_files import read_timings
        timings, kind = read_timings(self.filepath)
        result = lipsync_from_timings(timings, controls=live.live(ob).gui_names, fps=self.fps,
                                      visemes=kind == "visemes")
        return result.clip, 0.0


class _BakeRange:
    """A frame range to bake the face board over (-1: the scene's start or end)."""

    frame_start: IntProperty(name="Start", default=-1, description="First frame (-1: the scene's)")
    frame_end: IntProperty(name="End", default=-1, description="Last frame (-1: the scene's)")

    @classmethod
    def poll(cls, context):
        return _rig_of(context) is not None

    def frame_range(self, context) -> tuple:
        scene = context.scene
        return (scene.frame_start if self.frame_start < 0 else self.frame_start,
                scene.frame_end if self.frame_end < 0 else self.frame_end)


class DNARIG_OT_bake(_BakeRange, bpy.types.Operator):
    """Bake the face board to bone and shape-key keys (for export), ending the live link"""
    bl_idname = "dnarig.bake"
    bl_label = "Bake Face Board"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        n = animation.bake(_rig_of(context), *self.frame_range(context))
        self.report({"INFO"}, f"baked {n} frames")
        return {"FINISHED"}


class DNARIG_OT_bake_raw(_BakeRange, bpy.types.Operator, ExportHelper):
    """Bake the face board over a frame range to a clip of the raw controls it drives (GUI to raw; a raw clip keys
back onto the board through raw to GUI with Key Clip)"""
    bl_idname = "dnarig.bake_raw"
    bl_label = "Bake Face Board to Raw Clip"
    filename_ext = ".csv"
    filter_glob: StringProperty(default="*.csv;*.json", options={"HIDDEN"})

    def execute(self, context):
        from dnarig.errors import DNAError
        from dnarig.exchange.clip_files import write_clip
        try:
            clip = animation.raw_of_board(_rig_of(context), *self.frame_range(context))
            write_clip(clip, self.filepath)
        except (OSError, DNAError) as e:
            self.report({"ERROR"}, f"{self.filepath}: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {clip.frame_count} frames of {len(clip.names)} raw controls")
        return {"FINISHED"}


class EXPORT_SCENE_OT_metahuman_dna(bpy.types.Operator, ExportHelper):
    """Write the edited neutral mesh and joints back to a DNA (the rest of the source DNA as it was)"""
    bl_idname = "export_scene.metahuman_dna"
    bl_label = "Export MetaHuman DNA"
    filename_ext = ".dna"
    filter_glob: StringProperty(default="*.dna;*.json", options={"HIDDEN"})
    calibrate: BoolProperty(name="Carry joints with the mesh", default=False,
                            description="dnarig.edit calibrate: joints that skin an edited mesh follow it")

    @classmethod
    def poll(cls, context):
        return _rig_of(context) is not None

    def execute(self, context):
        from dnarig.errors import DNAError
        ob = _rig_of(context)
        if ob.mode == "EDIT":
            bpy.ops.object.mode_set(mode="OBJECT")
        try:
            n = writeback.write_back(ob, self.filepath, self.calibrate)
        except (OSError, DNAError) as e:
            self.report({"ERROR"}, f"{self.filepath}: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {self.filepath} ({n} edits)")
        return {"FINISHED"}


class DNARIG_PT_board(bpy.types.Panel):
    bl_label = "Face Board"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "DNA"

    @classmethod
    def poll(cls, context):
        return _rig_of(context) is not None

    def draw(self, context):
        ob = _rig_of(context)
        layout = self.layout
        layout.label(text=f"{ob.name}  LOD {ob[LOD]}")
        layout.prop(context.window_manager, "dnarig_search", text="", icon="VIEWZOOM")
        search = context.window_manager.dnarig_search.lower()
        for region, names in json.loads(ob[REGIONS]).items():
            shown = [n for n in names if search in n.lower()]
            if not shown:
                continue
            box = layout.box()
            box.label(text=f"{region} ({len(shown)})")
            col = box.column(align=True)
            for name in shown:
                col.prop(ob, f'["{name}"]', text=name, slider=True)


def _menu_import(self, context):
    self.layout.operator(IMPORT_SCENE_OT_metahuman_dna.bl_idname, text="MetaHuman DNA (.dna)")


def _menu_export(self, context):
    self.layout.operator(EXPORT_SCENE_OT_metahuman_dna.bl_idname, text="MetaHuman DNA (.dna)")


CLASSES = (IMPORT_SCENE_OT_metahuman_dna, DNARIG_OT_key_clip, DNARIG_OT_key_take, DNARIG_OT_key_timeline,
           DNARIG_OT_key_lipsync, DNARIG_OT_bake, DNARIG_OT_bake_raw, EXPORT_SCENE_OT_metahuman_dna,
           DNARIG_PT_board)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.WindowManager.dnarig_search = StringProperty(name="Search controls")
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)
    bpy.types.TOPBAR_MT_file_export.append(_menu_export)
    live.register()


def unregister() -> None:
    live.unregister()
    bpy.types.TOPBAR_MT_file_export.remove(_menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)
    del bpy.types.WindowManager.dnarig_search
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)

"""dnarig for Blender: MetaHuman DNA as a live rig with its face board.

File > Import > MetaHuman DNA (``bpy.ops.import_scene.metahuman_dna(filepath=..., lod=0)``)
builds the armature, the meshes of the LOD with their shape keys and a face board of custom
properties on the armature (one per GUI control, sidebar tab "DNA"); changing a control or the
frame evaluates the rig (see ``live``). ``bpy.ops.dnarig.key_clip`` keys a clip onto the board,
``bpy.ops.dnarig.bake`` bakes it to bone and shape-key keys, ``bpy.ops.export_scene.metahuman_dna``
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
                ob = import_dna(dna, rig, self.filepath, lod, self.custom_normals)
        except (OSError, DNAError) as e:
            self.report({"ERROR"}, f"{self.filepath}: {e}")
            return {"CANCELLED"}
        for w in caught:
            self.report({"WARNING"}, str(w.message))
        live.live(ob, dna, rig).sync(ob, force=True)
        context.view_layer.update()
        return {"FINISHED"}


class DNARIG_OT_key_clip(bpy.types.Operator, ImportHelper):
    """Key a clip (CSV or JSON of GUI controls) onto the face board"""
    bl_idname = "dnarig.key_clip"
    bl_label = "Key Clip on Face Board"
    bl_options = {"REGISTER", "UNDO"}
    filter_glob: StringProperty(default="*.csv;*.json", options={"HIDDEN"})
    frame_start: FloatProperty(name="Start frame", default=1.0, description="Scene frame of the clip's time 0")
    offset: FloatProperty(name="Timecode offset (s)", default=0.0, description="Seconds added to the clip's times")

    @classmethod
    def poll(cls, context):
        return _rig_of(context) is not None

    def execute(self, context):
        from dnarig.errors import DNAError
        from dnarig.exchange.clip_files import read_clip
        try:
            first, last = animation.key_clip(_rig_of(context), read_clip(self.filepath), self.frame_start, self.offset)
        except (OSError, DNAError, KeyError, ValueError) as e:
            self.report({"ERROR"}, f"{self.filepath}: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"keyed frames {first:g} to {last:g}")
        return {"FINISHED"}


class DNARIG_OT_bake(bpy.types.Operator):
    """Bake the face board to bone and shape-key keys (for export), ending the live link"""
    bl_idname = "dnarig.bake"
    bl_label = "Bake Face Board"
    bl_options = {"REGISTER", "UNDO"}
    frame_start: IntProperty(name="Start", default=-1, description="First frame (-1: the scene's)")
    frame_end: IntProperty(name="End", default=-1, description="Last frame (-1: the scene's)")

    @classmethod
    def poll(cls, context):
        return _rig_of(context) is not None

    def execute(self, context):
        scene = context.scene
        start = scene.frame_start if self.frame_start < 0 else self.frame_start
        end = scene.frame_end if self.frame_end < 0 else self.frame_end
        n = animation.bake(_rig_of(context), start, end)
        self.report({"INFO"}, f"baked {n} frames")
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


CLASSES = (IMPORT_SCENE_OT_metahuman_dna, DNARIG_OT_key_clip, DNARIG_OT_bake, EXPORT_SCENE_OT_metahuman_dna,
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

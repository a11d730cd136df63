"""Render the README's Blender picture headless: the demo head imported with the add-on, two
board controls set from Python, rendered with Cycles on the CPU.

    .venv/bin/python -c "import dnarig; from dnarig.rigs.demo_head import demo_head; dnarig.write(demo_head(), 'demo_head.dna')"
    .venv/bin/dnarig blender-addon -o dnarig_blender.zip --python 3.13
    .venv-blender/bin/python docs/blender_render.py dnarig_blender.zip demo_head.dna docs/blender_demo_head.png
"""

import os
import sys
import tempfile

os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="dnarig-render-user-")
import bpy  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Vector  # noqa: E402

zip_path, dna_path, out = (os.path.abspath(p) for p in sys.argv[1:4])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
bpy.ops.import_scene.metahuman_dna(filepath=dna_path, lod=0)
scene = bpy.context.scene
rig = next(o for o in scene.objects if o.type == "ARMATURE")
rig["CTRL_C_jaw.ty"] = 0.45
rig["CTRL_L_mouth_cornerPull.ty"] = 0.9
rig["CTRL_R_mouth_cornerPull.ty"] = 0.9
rig.update_tag()
bpy.context.view_layer.update()  # the add-on's handler evaluates the rig here

dg = bpy.context.evaluated_depsgraph_get()
points = []
for ob in scene.objects:
    if ob.type == "MESH":
        ev = ob.evaluated_get(dg)
        me = ev.to_mesh()
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        w = np.array(ev.matrix_world)
        points.append(co.reshape(-1, 3) @ w[:3, :3].T + w[:3, 3])
        ev.to_mesh_clear()
        mat = bpy.data.materials.new("skin")
        mat.diffuse_color = (0.8, 0.62, 0.55, 1)
        mat.use_nodes = True
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.8, 0.62, 0.55, 1)
        ob.data.materials.append(mat)
pts = np.concatenate(points)
center, size = (pts.max(0) + pts.min(0)) / 2, float(np.linalg.norm(pts.max(0) - pts.min(0)))
cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(cam)
cam.location = Vector(center) + Vector((size * 0.55, -size * 1.6, size * 0.15))  # the face looks down -Y
cam.rotation_euler = (Vector(center) - cam.location).to_track_quat("-Z", "Y").to_euler()
scene.camera = cam
sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
sun.data.energy = 3.0
sun.rotation_euler = (0.9, 0.2, -0.5)
scene.collection.objects.link(sun)
scene.world = bpy.data.worlds.new("world")
scene.world.color = (0.2, 0.22, 0.25)
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 24
scene.render.resolution_x, scene.render.resolution_y = 640, 640
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
print("wrote", out)

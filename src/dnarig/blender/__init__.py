"""dnarig in Blender: the extension builder (``dnarig blender-addon``) and the bpy-free parts
of the add-on (names that fit Blender, the rig bound to bones and shape keys). The add-on's
Blender-side code is package data under ``data/addon/`` and runs only inside Blender."""

"""The Blender tests: ``test_*.py`` here run in the main suite; ``headless/`` runs inside
Blender's Python (bpy, Python 3.13) and is collected only there, driven from
``test_headless.py`` as a subprocess."""

import importlib.util

collect_ignore = [] if importlib.util.find_spec("bpy") else ["headless"]

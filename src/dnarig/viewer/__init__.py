"""``dnarig view``: a live face board in the browser.

:func:`create_app` builds the Starlette app for one DNA (sliders for its GUI controls, a
three.js view of the deformed meshes streamed over a WebSocket, inspector panels, poses,
clips, glTF export); :func:`serve` runs it with uvicorn. Needs the ``view`` extra. An app:
may import every package of dnarig but :mod:`dnarig.cli`.
"""

from dnarig.viewer.server import create_app, serve

__all__ = ["create_app", "serve"]

"""Exporters for renderers and DCC tools: glTF 2.0 binary (:func:`export_glb`) and Wavefront
OBJ (:func:`export_obj`, :func:`export_posed_obj`)."""

from .gltf import export_glb
from .obj import export_obj, export_posed_obj

__all__ = ["export_glb", "export_obj", "export_posed_obj"]

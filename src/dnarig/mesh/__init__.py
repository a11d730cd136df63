"""The moving mesh: render meshes of a LOD, blend shapes, skinning and normals as batched
array functions (numba kernels), and the PNG renderer. May import :mod:`dnarig.rig` and
:mod:`dnarig.dna`.
"""

"""The DNA format: the data model, binary and JSON codecs (with their numba kernels), LOD
filtering, coordinate systems, derived queries, validation, diff, read/write, the float32 libm
and rotation maths. Imports nothing of dnarig but :mod:`dnarig.errors`: the bottom layer.
"""

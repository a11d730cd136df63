"""Evaluation, as RigLogic does it: the compiled :class:`~dnarig.rig.rig.Rig`, per-character
:class:`~dnarig.rig.rig.RigInstance`, ``stages/`` (GUI->raw, PSD, ML, RBF, joint groups,
twist/swing, blend shapes, animated maps), their numba kernels, the skeleton's forward kinematics
and result tables. May import :mod:`dnarig.dna` only.
"""

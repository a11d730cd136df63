"""Rigs made by dnarig: the bundled demo head, seeded synthetic rigs with the real MetaHuman
head's and body's dimensions (``synth/``, by preset and part), and the spec's worked examples.
May import :mod:`dnarig.mesh`, :mod:`dnarig.rig` and :mod:`dnarig.dna`; independent of
:mod:`dnarig.anim`.
"""

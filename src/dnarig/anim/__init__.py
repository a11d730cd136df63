"""Animation in control space: clips (named control curves over frames) and their evaluation
on a rig; mapping, mixing, lip sync, compression and baking build on them. May import
:mod:`dnarig.mesh`, :mod:`dnarig.rig` and :mod:`dnarig.dna`; file formats live above, in
:mod:`dnarig.exchange`.
"""

from dnarig.anim.mapping import map_take  # noqa: E402  (performance takes onto a rig: dnarig.anim.map_take)

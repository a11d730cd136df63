"""Non-linear animation mixing: timelines of clip, procedural and reaction layers.

:mod:`.spec` parses a timeline document, :mod:`.timeline` compiles it for a rig and mixes it
(batched, or live one frame at a time); :mod:`.layers`, :mod:`.masks`, :mod:`.curves`,
:mod:`.procedural` and :mod:`.reactions` are its parts.
"""

from dnarig.anim.mix.masks import MASK_REGIONS, SIDES, Mask, control_side
from dnarig.anim.mix.procedural import PROCEDURES, look_at
from dnarig.anim.mix.reactions import EMOTIONS, REACTIONS
from dnarig.anim.mix.spec import LayerSpec, TimelineSpec, parse_timeline
from dnarig.anim.mix.timeline import Timeline, gui_ranges, reaction_spec

__all__ = ["Timeline", "TimelineSpec", "LayerSpec", "parse_timeline", "gui_ranges", "reaction_spec", "Mask", "control_side",
           "MASK_REGIONS", "SIDES", "PROCEDURES", "EMOTIONS", "REACTIONS", "look_at"]

"""``rename``: give a joint, blend shape, mesh, animated map or control a new name."""

from __future__ import annotations

from dnarig.dna.model import DNA
from dnarig.errors import EditError
from dnarig.edit.indices import find

#: rename ``kind`` -> (definition attribute, what it is called in messages)
KINDS = {
    "joint": ("joint_names", "joint"),
    "blend_shape": ("blend_shape_channel_names", "blend shape"),
    "mesh": ("mesh_names", "mesh"),
    "animated_map": ("animated_map_names", "animated map"),
    "gui_control": ("gui_control_names", "GUI control"),
    "raw_control": ("raw_control_names", "raw control"),
}


def rename(dna: DNA, kind: str, from_: str, to: str) -> DNA:
    """Rename the ``kind`` element called ``from_`` to ``to`` (in place; returns ``dna``).
    ``kind`` is one of :data:`KINDS`; ``to`` must be a new, non-empty name."""
    if kind not in KINDS:
        raise EditError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if not isinstance(to, str) or not to:
        raise EditError(f"'to' must be a non-empty string, got {to!r}")
    attr, what = KINDS[kind]
    names = list(getattr(dna.definition, attr))
    i = find(names, from_, what)
    if to in names and names.index(to) != i:
        raise EditError(f"the rig already has a {what} named {to!r}")
    names[i] = to
    setattr(dna.definition, attr, names)
    return dna

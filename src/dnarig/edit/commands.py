"""``apply_commands``: run a list of edit commands (``{"op": ..., args}``) on a DNA.

Each op is a function ``op(dna, **args)`` that edits ``dna`` in place. Arguments that name a
file (``positions_file``, ``file``) may instead be given in memory under the key without the
``_file`` suffix (``positions``, ``weights``, ``deltas``), so Python callers need no temporary
files. After every step the DNA is validated (:func:`dnarig.validate`).
"""

from __future__ import annotations

import inspect
import re
from collections import Counter
import os
from typing import Any, Callable, Optional

import numpy as np

from dnarig.dna.model import DNA
from dnarig.dna.validate import validate
from dnarig.errors import DNAError, EditError
from dnarig.edit.calibrate import calibrate
from dnarig.edit.lod_generation import generate_lods
from dnarig.edit.lods import set_lods
from dnarig.edit.naming import rename
from dnarig.edit.removal import (clear_blend_shapes, remove_animated_map, remove_blend_shape, remove_joint,
                      remove_joint_animation, remove_mesh)
from dnarig.edit.setters import (prune_blend_shape_deltas, set_blend_shape_deltas, set_neutral_joint, set_skin_weights,
                      set_vertex_positions)
from dnarig.edit.transforms import rotate, scale, translate

#: op name -> function
OPS: dict[str, Callable[..., DNA]] = {
    "rename": rename,
    "remove_joint": remove_joint,
    "remove_blend_shape": remove_blend_shape,
    "remove_mesh": remove_mesh,
    "remove_animated_map": remove_animated_map,
    "remove_joint_animation": remove_joint_animation,
    "translate": translate,
    "rotate": rotate,
    "scale": scale,
    "set_neutral_joint": set_neutral_joint,
    "set_vertex_positions": set_vertex_positions,
    "set_skin_weights": set_skin_weights,
    "set_blend_shape_deltas": set_blend_shape_deltas,
    "prune_blend_shape_deltas": prune_blend_shape_deltas,
    "clear_blend_shapes": clear_blend_shapes,
    "set_lods": set_lods,
    "calibrate": calibrate,
    "generate_lods": generate_lods,
}

#: JSON keys that are Python keywords
_KEYWORDS = {"from": "from_"}
#: file keys -> (the in-memory argument they fill, what the file holds)
_FILES = {
    "positions_file": "positions",
    "file": {"set_skin_weights": "weights", "set_blend_shape_deltas": "deltas"},
}


def load_array(path: str) -> Any:
    """An array from ``.npy`` (dense) or ``.npz`` (a ``scipy.sparse`` matrix saved by
    ``scipy.sparse.save_npz``, or a single array)."""
    try:
        if path.lower().endswith(".npz"):
            with np.load(path, allow_pickle=False) as z:
                if "format" in z.files and "shape" in z.files:
                    import scipy.sparse as sp
                    return sp.load_npz(path)
                if len(z.files) != 1:
                    raise EditError(f"{path}: expected one array or a scipy.sparse matrix, got keys {z.files}")
                return z[z.files[0]]
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise EditError(f"cannot read array file {path}: {e}") from None


def _arguments(op: str, command: dict, base_dir: Optional[str]) -> dict:
    fn = OPS[op]
    params = list(inspect.signature(fn).parameters.values())[1:]
    names = {p.name for p in params}
    args: dict[str, Any] = {}
    for key, value in command.items():
        if key == "op":
            continue
        if key in _FILES:
            target = _FILES[key] if isinstance(_FILES[key], str) else _FILES[key].get(op)
            if target in names:
                if not isinstance(value, (str, os.PathLike)):
                    raise EditError(f"{key!r} must be a file path, got {value!r}")
                path = os.fspath(value)
                if base_dir is not None and not os.path.isabs(path):
                    path = os.path.join(base_dir, path)
                key, value = target, load_array(path)
        name = _KEYWORDS.get(key, key)
        if name not in names:
            known = ", ".join(sorted(p.name.rstrip("_") for p in params))
            raise EditError(f"unknown argument {key!r} (expected: {known})")
        if name in args:
            raise EditError(f"argument {key!r} given twice (as a file and in memory)")
        args[name] = value
    missing = [p.name.rstrip("_") for p in params if p.default is inspect.Parameter.empty and p.name not in args]
    if missing:
        raise EditError(f"missing argument(s): {', '.join(missing)}")
    return args


def _kind(problem: str) -> str:
    """A validation problem without its element positions (they shift when elements go)."""
    return re.sub(r"\d+", "#", problem)


def _kinds(problems: list) -> Counter:
    return Counter(_kind(p) for p in problems)


def apply_commands(dna: DNA, commands: list, base_dir: Optional[str] = None) -> DNA:
    """Run ``commands`` (a list of ``{"op": name, **args}``) in order on a copy of ``dna``
    and return it; ``dna`` itself is not changed. File arguments are relative to
    ``base_dir``. Each step is validated; the first failure raises :class:`EditError`
    naming the command index, op and problem."""
    if not isinstance(commands, list):
        raise EditError(f"commands must be a list of objects, got {type(commands).__name__}")
    out = dna.copy()
    known = _kinds(validate(out))  # problems the input already has (e.g. 2.1 files that dropped layers)
    for i, command in enumerate(commands):
        op = command.get("op") if isinstance(command, dict) else None
        try:
            if not isinstance(command, dict):
                raise EditError(f"expected an object with an 'op', got {command!r}")
            if op not in OPS:
                raise EditError(f"unknown op {op!r} (known: {', '.join(OPS)})")
            OPS[op](out, **_arguments(op, command, base_dir))
            found = validate(out)
            now = _kinds(found)
            problems = [p for p in found if now[_kind(p)] > known[_kind(p)]]
            if problems:
                more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
                raise EditError(f"the result fails validation: {problems[0]}{more}")
            known = now
        except EditError as e:
            raise EditError(e.problem, index=i, op=op) from None
        except (DNAError, ValueError, TypeError, IndexError) as e:
            raise EditError(f"{type(e).__name__}: {e}", index=i, op=op) from e
    return out

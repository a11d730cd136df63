"""Evaluation results as files: CSV, JSON or ``.npz`` (``dnarig eval -o``).

Every output value gets a column name, so a table of frames is self-describing:

- ``raw.<control>``, ``psd.<index>`` — the control vector's raw and corrective parts;
- ``<joint>.tx`` ... ``<joint>.sz`` (``.qx .qy .qz .qw`` for a quaternion rig) — joint deltas;
- ``<channel>`` for blend shape weights, ``<map>`` for animated map multipliers, each under
  the section it belongs to (``blend_shapes``, ``animated_maps``).

CSV has one row per frame (a ``frame`` column first); JSON holds the same as
``{"frames": F, "sections": {"joints": {"names": [...], "values": [[...], ...]}, ...}}``;
``.npz`` holds one float32 array per section plus its ``<section>_names``.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Sequence, Union

import numpy as np

from dnarig.dna.io import atomic_write

__all__ = ["SECTIONS", "result_table", "write_results", "results_format"]

#: the output sections, in file order
SECTIONS = ("raw", "psd", "joints", "blend_shapes", "animated_maps")

_EULER = ("tx", "ty", "tz", "rx", "ry", "rz", "sx", "sy", "sz")
_QUATERNION = ("tx", "ty", "tz", "qx", "qy", "qz", "qw", "sx", "sy", "sz")


def result_table(rig, outputs, sections: Sequence[str] = SECTIONS) -> dict[str, tuple[list[str], np.ndarray]]:
    """``section -> (column names, values (F, K) float32)`` for the frames of ``outputs``
    (any batch shape; a single frame gives ``F = 1``)."""
    table: dict[str, tuple[list[str], np.ndarray]] = {}
    frames = int(np.prod(outputs.raw.shape[:-1], dtype=np.int64))
    for section in sections:
        if section not in SECTIONS:
            raise ValueError(f"unknown output section {section!r}; choose from {', '.join(SECTIONS)}")
        values = np.asarray(getattr(outputs, section), np.float32)
        if section == "raw":
            names = [f"raw.{n}" for n in rig.raw_names]
        elif section == "psd":
            names = [f"psd.{i}" for i in range(values.shape[-1])]
        elif section == "joints":
            attrs = _QUATERNION if values.shape[-1] == 10 else _EULER
            names = [f"{j}.{a}" for j in rig.joint_names[:values.shape[-2]] for a in attrs]
        elif section == "blend_shapes":
            names = list(rig.blend_shape_names)
        else:
            names = list(rig.animated_map_names)
        table[section] = (names, values.reshape(frames, -1))
    return table


def results_format(path: Union[str, Path]) -> str:
    """``csv``, ``json`` or ``npz`` from the file name's suffix."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in ("csv", "json", "npz"):
        raise ValueError(f"{path}: output must end in .csv, .json or .npz")
    return suffix


def write_results(path: Union[str, Path], rig, outputs, sections: Sequence[str] = SECTIONS) -> Path:
    """Write ``outputs`` to ``path`` in the format its suffix names, atomically."""
    fmt = results_format(path)
    table = result_table(rig, outputs, sections)
    frames = next(iter(table.values()))[1].shape[0] if table else 0
    if fmt == "npz":
        buf = io.BytesIO()
        arrays = {}
        for section, (names, values) in table.items():
            arrays[section] = values
            arrays[f"{section}_names"] = np.asarray(names)
        np.savez_compressed(buf, **arrays)
        data = buf.getvalue()
    elif fmt == "json":
        doc = {"frames": frames, "sections": {s: {"names": n, "values": v.tolist()} for s, (n, v) in table.items()}}
        data = json.dumps(doc).encode()
    else:
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(["frame"] + [name for names, _ in table.values() for name in names])
        block = np.concatenate([np.arange(frames, dtype=np.float64)[:, None]]
                               + [v.astype(np.float64) for _, v in table.values()], axis=1)
        # 9 significant digits round-trip every float32
        np.savetxt(text, block, fmt=["%d"] + ["%.9g"] * (block.shape[1] - 1), delimiter=",")
        data = text.getvalue().encode()
    atomic_write(path, data)
    return Path(path)

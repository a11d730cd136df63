"""The binary DNA container: header, 2.1 section table, 2.2+ layer index, layer bodies.

Reading parses only the selected layers and jumps over the rest with the index's offsets;
writing reproduces the reference writer byte for byte (``dna-format.md`` 3.5-3.7).
"""

from __future__ import annotations

import struct
import warnings
from dataclasses import dataclass
from typing import Any, Iterable, Optional

from dnarig.dna.codecs import Cursor, FieldSpec, Out, ReadContext, field_specs, read_fields, write_fields
from dnarig.errors import DNASignatureError, DNAVersionError, DNAWarning
from dnarig.dna.model import (BEHAVIOR_PARTS, DNA, Behavior, Definition, Descriptor, FileVersion, Geometry,
                    JointBehaviorMetadata, LayerEntry, MachineLearnedBehavior, RBFBehavior,
                    RBFPoseControls, TwistSwingBehavior)

import numpy as np

SIGNATURE = b"DNA"
FOOTER = b"AND"
MAX_LOD_COUNT = 33  # the largest descriptor lodCount the reference reads


@dataclass(frozen=True)
class LayerSpec:
    """A known binary layer: its tag and version, where it lives in :class:`DNA`, since when."""

    tag: str
    layer_version: int
    attr: str
    cls: type
    since: int  # first file version (2.x minor) that holds it
    selection: str  # the ``layers=`` name that loads it

    @property
    def id(self) -> int:
        return int.from_bytes(self.tag.encode("ascii"), "big")

    @property
    def fields(self) -> list[FieldSpec]:
        own = _OWNER_TAG[self.cls]
        return [f for f in field_specs(self.cls) if (f.layer or own) == self.tag]


_V11, _V10 = 0x00010001, 0x00010000
_OWNER_TAG = {Descriptor: "desc", Definition: "defn", Behavior: "bhvr", Geometry: "geom",
              MachineLearnedBehavior: "mlbh", RBFBehavior: "rbfb", JointBehaviorMetadata: "jbmd",
              TwistSwingBehavior: "twsw"}

#: every known layer, in the order a writer creates a fresh index
LAYERS = (
    LayerSpec("desc", _V11, "descriptor", Descriptor, 2, "descriptor"),
    LayerSpec("defn", _V11, "definition", Definition, 2, "definition"),
    LayerSpec("bhvr", _V11, "behavior", Behavior, 2, "behavior"),
    LayerSpec("geom", _V11, "geometry", Geometry, 2, "geometry"),
    LayerSpec("mlbh", _V10, "ml", MachineLearnedBehavior, 3, "ml"),
    LayerSpec("rbfb", _V10, "rbf", RBFBehavior, 4, "rbf"),
    LayerSpec("rbfe", _V10, "rbf", RBFBehavior, 5, "rbf"),
    LayerSpec("jbmd", _V10, "joint_behavior_metadata", JointBehaviorMetadata, 4, "joint_behavior_metadata"),
    LayerSpec("twsw", _V10, "twist_swing", TwistSwingBehavior, 4, "twist_swing"),
    LayerSpec("mlbe", _V10, "ml", MachineLearnedBehavior, 6, "ml"),
    LayerSpec("dsce", _V10, "descriptor", Descriptor, 7, "descriptor"),
)
KNOWN = {(s.id, s.layer_version): s for s in LAYERS}
BY_TAG = {s.tag: s for s in LAYERS}

# --------------------------------------------------------------------------------------------
# Layer selection (``dna-format.md`` 9)

#: the ``layers=`` names and what each loads (prerequisites included)
SELECTIONS = {
    "descriptor": {"descriptor"},
    "definition": {"descriptor", "definition"},
    "behavior": {"descriptor", "definition", "behavior"},
    "geometry": {"descriptor", "definition", "geometry", "blend_shapes"},
    "geometry_without_blend_shapes": {"descriptor", "definition", "geometry"},
    "ml": {"descriptor", "definition", "ml"},
    "rbf": {"descriptor", "definition", "behavior", "rbf"},
    "joint_behavior_metadata": {"descriptor", "definition", "joint_behavior_metadata"},
    "twist_swing": {"descriptor", "definition", "twist_swing"},
}
SELECTIONS["all"] = set().union(*SELECTIONS.values())


def resolve_layers(layers: "str | Iterable[str] | None") -> frozenset:
    """The set of load flags for a ``layers=`` argument (one name or several)."""
    if layers is None:
        layers = "all"
    names = [layers] if isinstance(layers, str) else list(layers)
    flags: set = set()
    for n in names:
        if n not in SELECTIONS:
            raise ValueError(f"unknown layer selection {n!r}; expected one of {sorted(SELECTIONS)}")
        flags |= SELECTIONS[n]
    return frozenset(flags)


# --------------------------------------------------------------------------------------------
# Reading


def _parse_layer(cur: Cursor, dna: DNA, layer: LayerSpec, fields: Optional[list] = None) -> None:
    obj = getattr(dna, layer.attr)
    if obj is None:
        obj = layer.cls()
        setattr(dna, layer.attr, obj)
    fields = layer.fields if fields is None else fields
    if layer.tag == "desc":  # the reference rejects lodCount > 33 as malformed (error 202)
        k = [f.name for f in fields].index("lod_count")
        read_fields(cur, obj, fields[:k])
        at = cur.pos
        read_fields(cur, obj, fields[k:k + 1])
        if obj.lod_count > MAX_LOD_COUNT:
            raise cur.fail(f"expected a LOD count of at most {MAX_LOD_COUNT}, got {obj.lod_count}", at)
        fields = fields[k + 1:]
    read_fields(cur, obj, fields)


def read_binary(buf: Any, *, path: Optional[str] = None, layers: "str | Iterable[str] | None" = None,
                unknown_layers: str = "preserve", mapped: bool = False) -> DNA:
    """Parse a binary DNA held in ``buf`` (bytes, mmap or memoryview).

    ``mapped``: ``buf`` stays valid and unchanged as long as the DNA lives (always so for
    ``bytes``), so large joint matrices may stay views of it until first used."""
    if unknown_layers not in ("preserve", "ignore"):
        raise ValueError(f"unknown_layers must be 'preserve' or 'ignore', got {unknown_layers!r}")
    flags = resolve_layers(layers)
    cur = Cursor(buf, path=path)
    cur.field = "signature"
    if len(buf) < 3 or bytes(buf[:3]) != SIGNATURE:
        raise DNASignatureError(f"expected the signature b'DNA', got {bytes(buf[:3])!r}", path=path, offset=0,
                                field="signature")
    cur.pos = 3
    cur.field = "generation"
    generation = cur.u16()
    cur.field = "version"
    version = FileVersion(generation, cur.u16())
    layout = version.layout
    cur.ctx = ReadContext(layout, () if "blend_shapes" in flags else ("blend_shapes",),
                          keep=mapped or isinstance(buf, bytes))
    dna = DNA(version=version, descriptor=Descriptor())
    if layout == 1:
        _read_v21(cur, dna, flags)
    else:
        _read_indexed(cur, dna, flags, unknown_layers)
    if "rbf" in flags:
        synthesize_pose_controls(dna)
    if generation != 2:
        raise DNAVersionError(f"expected file format generation 2, got {version}", path=path, offset=3,
                              field="generation")
    return dna


def _read_indexed(cur: Cursor, dna: DNA, flags: frozenset, unknown_layers: str) -> None:
    cur.field = "index.count"
    n = cur.count(16)
    table = []
    for i in range(n):
        cur.field = f"index[{i}]"
        table.append((cur.u32(), cur.u32(), cur.u32(), cur.u32(), cur.pos - 16))
    file_end = cur.end
    for ident, lver, offset, size, at in table:
        entry = LayerEntry(ident, lver, offset=offset, size=size)
        end = offset + size
        if end > file_end:
            cur.field = f"index entry {entry.key}"
            raise cur.fail(f"expected the layer to lie within the file ({file_end} bytes), "
                           f"got offset {offset} + size {size}", at)
        layer = KNOWN.get((ident, lver))
        if layer is None:
            if unknown_layers == "preserve":
                entry.blob = bytes(cur.buf[offset:end])
                dna.layers.append(entry)
            continue
        dna.layers.append(entry)
        if layer.selection not in flags:
            continue
        cur.pos, cur.end = offset, end
        try:
            _parse_layer(cur, dna, layer)
        finally:
            cur.end = file_end
        cur.pos = end


def _read_v21(cur: Cursor, dna: DNA, flags: frozenset) -> None:
    cur.field = "sections"
    sections = [cur.u32() for _ in range(8)]
    desc = BY_TAG["desc"]
    cur.field = "sections[0]"
    cur.seek(sections[0])
    _parse_layer(cur, dna, desc)
    if "definition" in flags:
        cur.field = "sections[1]"
        cur.seek(sections[1])
        _parse_layer(cur, dna, BY_TAG["defn"])
    if "behavior" in flags:
        bhvr = BY_TAG["bhvr"]
        for k, part in enumerate(BEHAVIOR_PARTS):
            cur.field = f"sections[{3 + k}]"
            cur.seek(sections[3 + k])
            _parse_layer(cur, dna, bhvr, [f for f in bhvr.fields if f.group[:1] == part])
    if "geometry" in flags:
        cur.field = "sections[7]"
        cur.seek(sections[7])
        _parse_layer(cur, dna, BY_TAG["geom"])


def synthesize_pose_controls(dna: DNA) -> None:
    """Give every RBF pose its own pose control when the file has none (2.4 files;
    ``dna-format.md`` 8.1): output control ``R + P + M + pose``, weight 1, no inputs."""
    rbf = dna.rbf
    if rbf is None or rbf.pose_controls or not rbf.poses:
        return
    rbf.pose_control_names, rbf.pose_controls = _synthesized_pose_controls(dna)


def _synthesized_pose_controls(dna: DNA) -> tuple[list, list]:
    base = dna.raw_control_count + dna.psd_count + dna.ml_control_count
    poses = dna.rbf.poses
    # control indices are u16 and wrap as in the reference (validate() reports the overflow)
    return ([p.name for p in poses],
            [RBFPoseControls(np.zeros(0, np.uint16), np.array([(base + i) & 0xFFFF], np.uint16),
                             np.ones(1, np.float32)) for i in range(len(poses))])


# --------------------------------------------------------------------------------------------
# Writing


def layers_for_version(version: FileVersion) -> list[LayerSpec]:
    """The known layers a file of this version holds, in canonical order."""
    return [s for s in LAYERS if s.since <= version.layout]


def _encode(obj: Any, fields: list[FieldSpec]) -> bytes:
    out = Out()
    write_fields(out, obj, fields, 8)
    return bytes(out)


def warn_dropped(dna: DNA, version: FileVersion, kept_tags: Iterable[str]) -> None:
    """Warn for every layer (or newer field of a kept layer) that holds data the target drops.

    "Data" means anything beyond what a reader recreates by itself: a fresh layer, or for
    ``rbfe`` the pose controls synthesised for files without it.
    """
    kept = set(kept_tags)
    for layer in LAYERS:
        obj = getattr(dna, layer.attr)
        if obj is None:
            continue
        if layer.tag in kept:
            fields = [f for f in layer.fields if f.since > version.layout]
            what = f"{', '.join(f.name for f in fields)} of the {layer.tag!r} layer"
        else:
            fields, what = layer.fields, f"the {layer.tag!r} layer"
        baseline = layer.cls()
        if layer.tag == "rbfe" and obj.poses:
            baseline.pose_control_names, baseline.pose_controls = _synthesized_pose_controls(dna)
        if fields and _encode(obj, fields) != _encode(baseline, fields):
            warnings.warn(f"DNA {version} cannot hold {what}; its data is dropped", DNAWarning, stacklevel=4)


def plan_index(dna: DNA, version: FileVersion) -> list[LayerEntry]:
    """The index table a write at ``version`` produces.

    At the DNA's own version the index it was read with is kept as it is (unknown layers in
    place) and missing layers are appended, so a file is written back byte for byte. Written
    at another version, known layers the target cannot hold are dropped, with a
    :class:`DNAWarning` when they held data; unknown layers are kept.
    """
    supported = layers_for_version(version)
    keep_all = version == dna.version
    entries: list[LayerEntry] = []
    for e in dna.layers:
        layer = KNOWN.get((e.id, e.layer_version))
        if layer is None or keep_all or layer in supported:
            entries.append(e)
    present = {(e.id, e.layer_version) for e in entries}
    entries += [LayerEntry(s.id, s.layer_version) for s in supported if (s.id, s.layer_version) not in present]
    warn_dropped(dna, version, [KNOWN[(e.id, e.layer_version)].tag for e in entries if e.blob is None])
    return entries


def _write_layer(out: Out, dna: DNA, layer: LayerSpec, fields: Optional[list] = None) -> None:
    obj = getattr(dna, layer.attr)
    write_fields(out, obj if obj is not None else layer.cls(), layer.fields if fields is None else fields,
                 out.layout)


def write_binary(dna: DNA, version: Optional[FileVersion] = None) -> bytes:
    """Serialise ``dna`` at ``version`` (default: the DNA's own)."""
    version = dna.version if version is None else FileVersion.parse(version)
    if version.generation != 2:
        raise DNAVersionError(f"can only write file format generation 2, got {version}")
    out = Out()
    out.layout = version.layout
    out += SIGNATURE + struct.pack(">HH", version.generation, version.version)
    if out.layout == 1:
        _write_v21(out, dna, version)
        return bytes(out)
    entries = plan_index(dna, version)
    out += struct.pack(">I", len(entries))
    table_at = len(out)
    out += bytes(16 * len(entries))
    for i, e in enumerate(entries):
        start = len(out)
        if e.blob is not None:
            out += e.blob
        else:
            _write_layer(out, dna, KNOWN[(e.id, e.layer_version)])
        struct.pack_into(">IIII", out, table_at + 16 * i, e.id, e.layer_version, start, len(out) - start)
    return bytes(out)


def _write_v21(out: Out, dna: DNA, version: FileVersion) -> None:
    warn_dropped(dna, version, ("desc", "defn", "bhvr", "geom"))
    table_at = len(out)
    out += bytes(32)
    sections = [0] * 8
    sections[0] = len(out)
    _write_layer(out, dna, BY_TAG["desc"])
    sections[1] = len(out)
    _write_layer(out, dna, BY_TAG["defn"])
    bhvr = BY_TAG["bhvr"]
    for k, part in enumerate(BEHAVIOR_PARTS):
        sections[3 + k] = len(out)
        _write_layer(out, dna, bhvr, [f for f in bhvr.fields if f.group[:1] == part])
    sections[2] = sections[3]
    sections[7] = len(out)
    _write_layer(out, dna, BY_TAG["geom"])
    out += FOOTER
    struct.pack_into(">8I", out, table_at, *sections)

"""The bake store: a Zarr v3 store (a path or any fsspec URL) holding one group per character and
take, ``<dna-stem>/<take-stem>/<output>`` (``.../<take-stem>/lod<N>/<output>`` when several LODs
are baked), and a manifest of the chunks that are done.

Arrays are float32 ``(frames, ...)`` chunked by frames and compressed (zstd level 1):
``joints (frames, joints, 9)``, ``blend_shapes (frames, channels)``, ``animated_maps (frames,
maps)`` and ``vertices/<mesh> (frames, V, 3)``. Group attributes: ``fps``, ``lod``, ``frames``,
``chunk_frames``, ``dnarig_version``, ``dna_sha256`` (hex), ``dna``, ``take`` and
``ignored_controls``; each array's ``names`` labels its second axis (its mesh name for vertices).

The manifest is one small JSON object per done chunk, ``_manifest/<group>/<chunk>.json``,
written after the chunk's arrays: a chunk without its record is redone, so a write torn by a
killed worker is never trusted.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from dnarig.errors import StoreError

#: zstd level 1: 2.5x faster than Zarr's default (level 3) on baked curves, and no larger
#: (512 frames of the MetaHuman-scale head: 0.18 s against 0.45 s, ratio 2.38 against 2.23)
COMPRESSION_LEVEL = 1

#: every chunk is written, all-zero ones too: Zarr's test for a chunk equal to the fill value
#: costs about as much as compressing it (40 % of a 512-frame MetaHuman-scale write)
_ARRAY_CONFIG = {"write_empty_chunks": True}

__all__ = ["ArraySpec", "GroupSpec", "group_path", "open_store", "store_bytes", "prepare_group", "done_chunks", "write_chunk", "MANIFEST"]

MANIFEST = "_manifest"


@dataclass(frozen=True)
class ArraySpec:
    """One array of a group: ``name`` (e.g. ``joints`` or ``vertices/head_lod0_mesh``), the shape
    after the frame axis, and the ``names`` labelling it."""

    name: str
    tail: tuple[int, ...]
    names: tuple[str, ...]


@dataclass(frozen=True)
class GroupSpec:
    """One group of the store: a take baked onto a DNA at one LOD."""

    path: str
    frames: int
    chunk_frames: int
    arrays: tuple[ArraySpec, ...]
    attrs: dict

    @property
    def chunk_count(self) -> int:
        return -(-self.frames // self.chunk_frames)


def group_path(dna_stem: str, take_stem: str, lod: int, several_lods: bool) -> str:
    return f"{dna_stem}/{take_stem}" + (f"/lod{lod}" if several_lods else "")


def _fs(url: str) -> tuple[Any, str]:
    import fsspec
    return fsspec.core.url_to_fs(url)


def open_store(url: str) -> Any:
    """The root group of the store at ``url``, created if needed, after a write probe: raises
    :class:`StoreError` at once when it cannot be written."""
    import zarr
    from dnarig import __version__
    try:
        fs, root = _fs(url)
        if fs.isfile(root):
            raise StoreError("is a file, not a store directory", url=url)
        group = zarr.open_group(url, mode="a", zarr_format=3)
        group.attrs["dnarig_version"] = __version__
        group.require_group(MANIFEST)                        # a group, so Zarr tools know the folder
        fs.makedirs(f"{root}/{MANIFEST}", exist_ok=True)
        fs.pipe_file(f"{root}/{MANIFEST}/.probe", b"ok")
        fs.rm_file(f"{root}/{MANIFEST}/.probe")
    except StoreError:
        raise
    except Exception as exc:  # OSError, PermissionError, fsspec and zarr errors alike
        raise StoreError(f"cannot write the store: {type(exc).__name__}: {exc}", url=url) from None
    return group


def _manifest_dir(url: str, path: str) -> tuple[Any, str]:
    fs, root = _fs(url)
    return fs, f"{root}/{MANIFEST}/{path}"


def prepare_group(url: str, spec: GroupSpec, force: bool) -> None:
    """Create the group's arrays, or keep them when they exist with the same layout and the same
    DNA and take (else, or with ``force``, recreate them and forget their done chunks)."""
    import zarr
    from zarr.codecs import ZstdCodec
    root = zarr.open_group(url, mode="a", zarr_format=3)
    keep = not force and spec.path in root and _same(root[spec.path], spec)
    if keep:
        return
    fs, manifest = _manifest_dir(url, spec.path)
    if fs.exists(manifest):
        fs.rm(manifest, recursive=True)
    group = root.require_group(spec.path)
    for name in list(group.array_keys()):
        del group[name]
    for array in spec.arrays:
        z = group.create_array(array.name, shape=(spec.frames, *array.tail), dtype="float32",
                               chunks=(spec.chunk_frames, *array.tail), fill_value=0.0, overwrite=True,
                               compressors=ZstdCodec(level=COMPRESSION_LEVEL), config=_ARRAY_CONFIG)
        z.attrs["names"] = list(array.names)
    group.attrs.update(spec.attrs)


def _same(group: Any, spec: GroupSpec) -> bool:
    attrs = dict(group.attrs)
    if any(attrs.get(k) != v for k, v in spec.attrs.items()):
        return False
    for array in spec.arrays:
        try:
            z = group[array.name]
        except KeyError:
            return False
        if z.shape != (spec.frames, *array.tail) or z.chunks[0] != spec.chunk_frames:
            return False
    return True


def done_chunks(url: str, path: str) -> set[int]:
    """Indices of the chunks of group ``path`` the manifest records as done."""
    fs, manifest = _manifest_dir(url, path)
    done = set()
    for entry in fs.glob(f"{manifest}/*.json"):
        try:
            record = json.loads(fs.cat_file(entry))
            done.add(int(record["chunk"]))
        except (ValueError, KeyError, TypeError):
            continue                                         # a torn record: the chunk is redone
    return done


def write_chunk(url: str, path: str, chunk: int, start: int, arrays: dict[str, np.ndarray]) -> int:
    """Write ``arrays`` (float32 ``(n, ...)``) at frames ``start:start+n`` of group ``path``, then
    record ``chunk`` as done. Returns the bytes of the arrays (uncompressed)."""
    import zarr
    group = zarr.open_group(url, mode="r+", path=path, zarr_format=3)
    nbytes = 0
    for name, values in arrays.items():
        group[name][start:start + len(values)] = values
        nbytes += values.nbytes
    fs, manifest = _manifest_dir(url, path)
    frames = len(next(iter(arrays.values()))) if arrays else 0
    fs.makedirs(manifest, exist_ok=True)
    record = json.dumps({"chunk": chunk, "start": start, "frames": frames, "bytes": nbytes}).encode()
    fs.pipe_file(f"{manifest}/{chunk}.json", record)
    return nbytes


def store_bytes(url: str) -> Optional[int]:
    """Bytes the store occupies, or ``None`` where the filesystem cannot say."""
    try:
        fs, root = _fs(url)
        return int(fs.du(root))
    except Exception:
        return None

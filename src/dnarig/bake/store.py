"""The bake store: a Zarr v3 store (a path or any fsspec URL) holding one group per character and
take, ``<dna-stem>/<take-stem>/<output>`` (``.../<take-stem>/lod<N>/<output>`` when several LODs
are baked), and a manifest of the chunks that are done.

Arrays are float32 ``(frames, ...)`` chunked by frames and compressed (:data:`BLOSC`):
``joints (frames, joints, 9)``, ``blend_shapes (frames, channels)``, ``animated_maps (frames,
maps)`` and ``vertices/<mesh> (frames, V, 3)``. Group attributes: ``fps``, ``lod``, ``frames``,
``chunk_frames``, ``dnarig_version``, ``dna_sha256`` (hex), ``dna``, ``take`` and
``ignored_controls``; each array's ``names`` labels its second axis (its mesh name for vertices).

The manifest is one small JSON object per done chunk, ``_manifest/<group>/<chunk>.json``,
written after the chunk's arrays: a chunk without its record is redone, so a write torn by a
killed worker is never trusted.

A chunk is evaluated into a :class:`ChunkBuffer`, already in its stored layout, then encoded
here and written as one object through fsspec (on a local disk: a temporary file renamed into
place), bypassing Zarr's write path; the objects are exactly those Zarr writes for the same
values, so any Zarr v3 reader opens the store.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from dnarig.errors import StoreError

#: the arrays' chunk codecs: the frame axis goes last (Zarr's transpose codec), so each channel's
#: curve over a chunk's frames is contiguous, and Blosc byte-shuffles the float32s and compresses
#: them with LZ4. On 1,024 frames of real motion on the MetaHuman-scale head: 3.1x smaller than
#: the floats and 0.02 s of CPU, against 2.55x and 0.15 s for zstd level 1 in frame order.
BLOSC = {"cname": "lz4", "clevel": 5, "shuffle": "shuffle", "typesize": 4, "blocksize": 0}
#: chunk keys ``c/<frame chunk>/0/...`` (Zarr v3's default encoding, spelled out)
CHUNK_KEYS = {"name": "default", "separator": "/"}

__all__ = ["ArraySpec", "GroupSpec", "ChunkBuffer", "BLOSC", "CHUNK_KEYS", "group_path", "open_store", "store_bytes", "prepare_group", "done_chunks", "write_chunk", "MANIFEST"]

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
    DNA and take (else recreate them); forget their done chunks when recreated or with ``force``
    (the arrays are kept then: every chunk is redone and overwritten in place)."""
    import zarr
    root = zarr.open_group(url, mode="a", zarr_format=3)
    same = spec.path in root and _same(root[spec.path], spec)
    if same and not force:
        return
    fs, manifest = _manifest_dir(url, spec.path)
    if fs.exists(manifest):
        fs.rm(manifest, recursive=True)
    if same:
        return
    group = root.require_group(spec.path)
    for name in list(group.array_keys()):
        del group[name]
    for array in spec.arrays:
        filters, serializer, compressors = _codecs(1 + len(array.tail))
        z = group.create_array(array.name, shape=(spec.frames, *array.tail), dtype="float32",
                               chunks=(spec.chunk_frames, *array.tail), fill_value=0.0, overwrite=True,
                               filters=filters, serializer=serializer, compressors=compressors,
                               chunk_key_encoding=CHUNK_KEYS)
        z.attrs["names"] = list(array.names)
    group.attrs.update(spec.attrs)


def _codecs(ndim: int) -> tuple[Any, Any, Any]:
    """Zarr's filters, serializer and compressors of an ``ndim``-dimensional array (:data:`BLOSC`)."""
    from zarr.codecs import BloscCodec, BytesCodec, TransposeCodec
    return TransposeCodec(order=(*range(1, ndim), 0)), BytesCodec(endian="little"), BloscCodec(**BLOSC)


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
        if [c.to_dict() for c in z.metadata.codecs] != [c.to_dict() for c in _codecs(z.ndim)]:
            return False                                     # another layout (an older dnarig's)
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


class ChunkBuffer:
    """One chunk of one array in its stored layout: ``layout`` is float32 ``(*tail,
    chunk_frames)``, the frame axis last (:data:`BLOSC`). Frames are put in order from 0; those
    after the last put are stored as 0, the fill value (so a clip's last, short chunk is stored
    whole, as Zarr stores it). :meth:`clear` readies the buffer for the next chunk of the same
    array, reusing its memory."""

    def __init__(self, tail: tuple[int, ...], chunk_frames: int) -> None:
        self.layout = np.zeros((*tail, chunk_frames), np.float32)
        self.frames = 0

    def clear(self) -> None:
        self.frames = 0

    def put(self, start: int, values: np.ndarray) -> None:
        """Frames ``start:start + n`` of the chunk from ``values (n, *tail)``."""
        self.layout[..., start:start + len(values)] = np.moveaxis(values, 0, -1)
        self.frames = max(self.frames, start + len(values))

    @property
    def nbytes(self) -> int:
        """Bytes of the frames put (as float32, uncompressed)."""
        return self.layout[..., :self.frames].nbytes

    def encode(self) -> bytes:
        """The chunk's stored object: the layout's bytes, compressed by Blosc as Zarr would."""
        self.layout[..., self.frames:] = 0.0
        return _blosc().encode(self.layout)


@functools.cache
def _blosc() -> Any:
    import numcodecs.blosc
    from numcodecs import Blosc
    numcodecs.blosc.use_threads = False                      # one thread per task, as Zarr sets it
    shuffle = {"noshuffle": Blosc.NOSHUFFLE, "shuffle": Blosc.SHUFFLE, "bitshuffle": Blosc.BITSHUFFLE}
    return Blosc(**(BLOSC | {"shuffle": shuffle[BLOSC["shuffle"]]}))


def _put(fs: Any, path: str, data: bytes) -> None:
    """Write one object atomically: a local file through a rename, else fsspec's put of the
    whole object (atomic on object stores)."""
    from fsspec.implementations.local import LocalFileSystem

    from dnarig.dna.io import atomic_write
    if isinstance(fs, LocalFileSystem):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        atomic_write(path, data)
    else:
        fs.pipe_file(path, data)


def write_chunk(url: str, path: str, chunk: int, start: int, buffers: dict[str, ChunkBuffer]) -> int:
    """Write chunk ``chunk`` (frames ``start:start + n``) of each array of group ``path`` from
    ``buffers`` (array name -> :class:`ChunkBuffer`), then record it as done. Returns the bytes
    of the frames written (uncompressed)."""
    fs, root = _fs(url)
    nbytes = 0
    for name, buffer in buffers.items():
        key = "/".join(["c", str(chunk)] + ["0"] * (buffer.layout.ndim - 1))
        _put(fs, f"{root}/{path}/{name}/{key}", buffer.encode())
        nbytes += buffer.nbytes
    frames = max((b.frames for b in buffers.values()), default=0)
    record = json.dumps({"chunk": chunk, "start": start, "frames": frames, "bytes": nbytes}).encode()
    _put(fs, f"{root}/{MANIFEST}/{path}/{chunk}.json", record)
    return nbytes


def sweep_partial_writes(url: str, paths: Sequence[str]) -> int:
    """Remove the temporary files that workers killed mid-write left in groups ``paths`` (on a
    local disk; object stores leave none), once the run's tasks for them are all finished: their
    chunks were then redone and renamed into place. Returns how many were removed."""
    from fsspec.implementations.local import LocalFileSystem
    fs, root = _fs(url)
    if not isinstance(fs, LocalFileSystem):
        return 0
    removed = 0
    for path in paths:
        for stale in Path(root, path).rglob(".dnarig-*.tmp"):
            try:
                stale.unlink()
                removed += 1
            except FileNotFoundError:
                pass
    return removed


def store_bytes(url: str) -> Optional[int]:
    """Bytes the store occupies, or ``None`` where the filesystem cannot say."""
    try:
        fs, root = _fs(url)
        return int(fs.du(root))
    except Exception:
        return None

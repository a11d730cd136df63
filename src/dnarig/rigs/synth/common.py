"""Shared pieces of the synthetic rigs: dtypes, RBF enumerations, seeded random streams and
small geometric and naming helpers."""

from __future__ import annotations

import math
import re
import zlib
from typing import Sequence

import numpy as np

from dnarig.dna.model import LODMapping


F32, U16, U32 = np.float32, np.uint16, np.uint32

# RBF enumerations (dna-format.md 6.12-6.17)
EUCLIDEAN, QUATERNION, SWING, TWIST = 0, 1, 2, 3
_METHOD_TAGS = ("euclid", "quat", "swing", "twist")
_U16_LIMIT = 1 << 16


# ==================================================================================== helpers

class _Streams:
    """Independent, named random streams derived from one seed."""

    def __init__(self, seed: int) -> None:
        self.seed = int(seed) % (1 << 64)

    def __call__(self, name: str) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed, zlib.crc32(name.encode())]))


def _apportion(total: int, weights: Sequence[float]) -> np.ndarray:
    """Split ``total`` into integer parts proportional to ``weights`` (largest remainders)."""
    w = np.asarray(weights, np.float64)
    if total <= 0 or not len(w) or w.sum() <= 0:
        return np.zeros(len(w), np.int64)
    exact = total * w / w.sum()
    parts = np.floor(exact).astype(np.int64)
    rest = total - parts.sum()
    order = np.argsort(-(exact - parts), kind="stable")
    parts[order[:rest]] += 1
    return parts


def _covering_choice(rng: np.random.Generator, count: int, weights: Sequence[float]) -> np.ndarray:
    """``count`` categories drawn by ``weights``, each positive-weight category at least once
    when ``count`` allows (so small rigs still exercise every variant)."""
    w = np.asarray(weights, np.float64)
    positive = np.flatnonzero(w > 0)
    first = rng.permutation(positive)[:count]
    rest = rng.choice(len(w), count - len(first), p=w / w.sum())
    return rng.permutation(np.concatenate([first, rest]).astype(np.int64))


def _lod_mapping(lists: Sequence[Sequence[int]]) -> LODMapping:
    """A :class:`LODMapping` with identical per-LOD lists stored once."""
    seen: dict = {}
    indices, lods = [], []
    for lst in lists:
        a = np.asarray(lst, U16)
        key = a.tobytes()
        if key not in seen:
            seen[key] = len(indices)
            indices.append(a)
        lods.append(seen[key])
    return LODMapping(np.asarray(lods, U16), indices)


def _levels(ranks: np.ndarray, per_lod: Sequence[int]) -> np.ndarray:
    """Lowest-detail LOD of each element from its importance rank (-1: in no LOD)."""
    per = np.asarray(per_lod, np.int64)
    return (ranks[:, None] < per[None, :]).sum(axis=1) - 1


def _unique_names(names: Sequence[str]) -> list:
    """``names`` with repeats made unique by a numeric suffix."""
    out, seen = [], set()
    for n in names:
        m, k = n, 2
        while m in seen:
            m, k = f"{n}{k}", k + 1
        seen.add(m)
        out.append(m)
    return out


def _snake(name: str) -> str:
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name).lower()


def _rotvec_to_quat(rv: np.ndarray) -> np.ndarray:
    """Rotation vectors (radians) -> unit quaternions ``x, y, z, w`` (float64)."""
    rv = np.asarray(rv, np.float64).reshape(-1, 3)
    angle = np.linalg.norm(rv, axis=1)
    axis = np.divide(rv, angle[:, None], out=np.zeros_like(rv), where=angle[:, None] > 0)
    return np.concatenate([axis * np.sin(angle / 2)[:, None], np.cos(angle / 2)[:, None]], axis=1)


def _fibonacci_sphere(n: int, offset: float = 0.0) -> np.ndarray:
    """``n`` roughly evenly spread unit vectors."""
    k = np.arange(n) + 0.5
    y = 1 - 2 * k / max(n, 1)
    r = np.sqrt(np.clip(1 - y * y, 0, 1))
    phi = k * math.pi * (3 - math.sqrt(5)) + offset
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=1)


def _direction(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Unit vectors from azimuth (about +y, 0 = +z front, +90 = +x) and elevation, degrees."""
    az, el = np.radians(azimuth), np.radians(elevation)
    return np.stack([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)], axis=-1)

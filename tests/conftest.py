"""Shared test fixtures: where the golden conformance corpus lives.

The corpus is required: a run without it fails at start-up instead of skipping tests.
"""

from __future__ import annotations

import getpass
import hashlib
import os
import tempfile
from pathlib import Path

import pytest


def _kernel_sources_digest() -> str:
    """A digest of every source module that compiles numba kernels. numba revalidates a cached
    function against its own file only, and the compiled pipeline embeds kernels of other
    modules: a cache directory per digest means an edited kernel is never run from stale code."""
    digest = hashlib.sha256()
    for path in sorted((Path(__file__).resolve().parents[1] / "src" / "dnarig").rglob("*.py")):
        text = path.read_bytes()
        if b"numba" in text:
            digest.update(path.name.encode() + text)
    return digest.hexdigest()[:12]


# Each pytest-xdist worker keeps its own numba cache: two processes that save different
# signatures of one cached function at the same moment can leave an index entry pointing at the
# other's machine code (numba's cache is not multi-process safe), which crashes a later load.
if os.environ.get("PYTEST_XDIST_WORKER") and "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(
        tempfile.gettempdir(),
        f"dnarig-numba-{getpass.getuser()}-{_kernel_sources_digest()}-{os.environ['PYTEST_XDIST_WORKER']}")

from support.reference_view import corpus_dir


def pytest_configure(config: pytest.Config) -> None:
    path = corpus_dir()
    if not (path / "manifest.json").exists():
        raise pytest.UsageError(f"conformance corpus not found at {path} (set DNARIG_CONFORMANCE)")


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The conformance corpus directory (``$DNARIG_CONFORMANCE`` or ``tests/data/conformance``)."""
    return corpus_dir()

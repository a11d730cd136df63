"""Shared test fixtures: where the golden conformance corpus lives."""

from __future__ import annotations

from pathlib import Path

import pytest

from reference_view import corpus_dir


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The conformance corpus directory (``$DNARIG_CONFORMANCE`` or ``<repo>/../shared/conformance``)."""
    path = corpus_dir()
    if not (path / "manifest.json").exists():
        pytest.skip(f"conformance corpus not found at {path} (set DNARIG_CONFORMANCE)")
    return path

"""Shared test fixtures: where the golden conformance corpus lives.

The corpus is required: a run without it fails at start-up instead of skipping tests.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from support.reference_view import corpus_dir


def pytest_configure(config: pytest.Config) -> None:
    path = corpus_dir()
    if not (path / "manifest.json").exists():
        raise pytest.UsageError(f"conformance corpus not found at {path} (set DNARIG_CONFORMANCE)")


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The conformance corpus directory (``$DNARIG_CONFORMANCE`` or ``tests/data/conformance``)."""
    return corpus_dir()

"""Shared fixtures: the project's test data lives in ../shared/data (see its README).

Missing data skips a test on a developer's machine; with the environment variable ``CI`` set it
fails it, so a CI run without the data cannot pass by skipping everything that needs it.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (ROOT / ".." / "shared" / "data").resolve()


def missing(reason: str):
    """Skip with *reason*, or fail with it when ``CI`` is set (never returns)."""
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI is set: missing test data is a failure, not a skip)", pytrace=False)
    pytest.skip(reason)


def _require(path: Path, what: str | None = None) -> Path:
    path = Path(path)
    if not path.exists():
        missing(f"{what or 'test data'} not found at {path}")
    return path


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path to ../shared/data; skips the test (fails it under ``CI``) where it is absent."""
    return _require(SHARED_DATA, "shared test data")


@pytest.fixture(scope="session")
def require_data():
    """``require_data(path, what)`` → *path*; skips (fails under ``CI``) where it does not exist."""
    return _require

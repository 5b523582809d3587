"""Fixtures of the harness tests: tiny cases, a test-only slow method."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


@pytest.fixture
def sleepy_env(monkeypatch):
    """Make the child processes register the ``sleepy`` test method."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        filter(None, [str(HERE), os.environ.get("PYTHONPATH", "")])))
    monkeypatch.setenv("COMPARISONS_PRELOAD", "_cmp_sleepy")
    yield

"""Shared test fixtures.

Golden vectors live in ``../shared/golden`` beside the checkout (present in development and
CI); ``BA2C_GOLDEN_DIR`` overrides the location. Where they are absent the tests that need
them are skipped with that reason.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

GOLDEN_DIR = Path(
    os.environ.get("BA2C_GOLDEN_DIR", Path(__file__).resolve().parents[2] / "shared" / "golden")
)


@pytest.fixture(scope="session")
def golden_dir() -> Path:
    """Folder of the FG-BNN golden vectors, or skip."""
    if not GOLDEN_DIR.is_dir():
        pytest.skip(f"golden vectors not found at {GOLDEN_DIR} (set BA2C_GOLDEN_DIR)")
    return GOLDEN_DIR

"""Shared test settings: the repository's folders from this file, never from the working
directory, so that ``pytest /path/to/covana/tests`` passes from any folder."""

from __future__ import annotations

from pathlib import Path

import pytest

#: the repository's root (this file is ``tests/conftest.py``)
ROOT = Path(__file__).resolve().parents[1]
#: the example inputs the README and the tests use
EXAMPLES = ROOT / "examples"


@pytest.fixture
def examples_dir() -> Path:
    """The repository's ``examples/`` folder, whatever the working directory."""
    return EXAMPLES

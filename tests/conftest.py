"""Fixtures shared by the test packages: small frame-format datasets made in numpy."""

from __future__ import annotations

from pathlib import Path

import pytest

from realdata.toy import make_toy_dataset


@pytest.fixture
def toy_dataset(tmp_path: Path) -> Path:
    return make_toy_dataset(tmp_path / "toy")

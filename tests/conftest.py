"""Shared fixtures: repository paths and the two shipped airship models."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
AIRSHIPS = REPO / "configs" / "airships"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def as800():
    from airship_sitl.physics.params import load_airship_model

    return load_airship_model(AIRSHIPS / "as800.yaml")


@pytest.fixture(scope="session")
def indoor():
    from airship_sitl.physics.params import load_airship_model

    return load_airship_model(AIRSHIPS / "indoor_blimp.yaml")

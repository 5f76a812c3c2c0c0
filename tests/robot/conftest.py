"""Shared fixtures for the simulated Baxter tests."""

from __future__ import annotations

import pytest

from ergoglove.robot import BaxterRobot


@pytest.fixture
def robot() -> BaxterRobot:
    return BaxterRobot()

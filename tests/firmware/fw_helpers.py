"""Shared by the firmware image checks."""

from __future__ import annotations

import os
import shutil

import pytest


def need_tool(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        msg = (f"{tool} not found (apt-get install gcc-arm-none-eabi "
               "libnewlib-arm-none-eabi)")
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true: {msg}")
        pytest.skip(msg)
    return path

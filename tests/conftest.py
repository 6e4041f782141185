"""Shared test configuration: tests marked ``slow`` run only with ``SWQP_SLOW=1``."""

from __future__ import annotations

import os

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("SWQP_SLOW"):
        return
    skip = pytest.mark.skip(reason="slow: set SWQP_SLOW=1 to run it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)

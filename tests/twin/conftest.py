"""Fixtures the cell's tests share: the default cell, and the two-robot, two-human layout."""

from __future__ import annotations

import pytest

from fatigue_auction.twin.cell import Cell
from fatigue_auction.twin.scenario import Scenario, load_scenario


@pytest.fixture(scope="session")
def two_by_two() -> Scenario:
    """The bundled cell with two robots and two humans (twin/scenarios/cell_2x2.toml)."""
    return load_scenario("cell_2x2")


@pytest.fixture(scope="session", params=["1x1", "2x2"])
def one_and_two_by_two(request, two_by_two) -> Scenario:
    """The paper's cell, then the two-by-two one."""
    return load_scenario() if request.param == "1x1" else two_by_two


@pytest.fixture(scope="module")
def cell():
    """The paper's cell (one robot, one human), shared by a test module; tests reset it as they need."""
    with Cell() as c:
        yield c

"""The sweep's garbage-collector settings (statics.heap) are its own and are undone after it."""

from __future__ import annotations

import gc

import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.statics.climb import climb
from xxbot.statics.heap import YOUNG_THRESHOLD, fewer_collections


@pytest.fixture
def collector():
    """The collector as the test found it, put back afterwards whatever the test did."""
    threshold, enabled, frozen = gc.get_threshold(), gc.isenabled(), gc.get_freeze_count()
    yield threshold
    gc.set_threshold(*threshold)
    (gc.enable if enabled else gc.disable)()
    if gc.get_freeze_count() and not frozen:
        gc.unfreeze()


def test_a_climb_runs_with_fewer_collections_and_restores_the_collector(collector):
    seen = []

    def look(k, n, station):
        seen.append((gc.get_threshold()[0], gc.get_freeze_count(), n))

    res = climb(default_robot(), Terrain.staircase(0.14, 0.25, 1), "ascend", 0.05,
                progress=look)
    # once a station of the sweep's grid (the passes after it may add stations off the grid)
    assert res.stations and len(seen) == seen[0][2] <= len(res.stations)
    assert all(young >= YOUNG_THRESHOLD and frozen > 0 for young, frozen, _ in seen)
    assert gc.get_threshold() == collector
    assert gc.get_freeze_count() == 0


def test_nested_blocks_restore_at_the_outermost_and_after_an_error(collector):
    with pytest.raises(RuntimeError, match="inside"), fewer_collections():
        with fewer_collections():
            pass
        assert gc.get_threshold()[0] == max(collector[0], YOUNG_THRESHOLD)
        assert gc.get_freeze_count() > 0
        raise RuntimeError("inside")
    assert gc.get_threshold() == collector
    assert gc.get_freeze_count() == 0


def test_a_heap_frozen_before_stays_frozen(collector):
    # (a frozen object can still be freed by its reference count: the count is not exact)
    gc.freeze()
    assert gc.get_freeze_count() > 0
    with fewer_collections():
        assert gc.get_threshold()[0] == max(collector[0], YOUNG_THRESHOLD)
    assert gc.get_freeze_count() > 0  # not unfrozen by the block
    assert gc.get_threshold() == collector


def test_a_disabled_collector_is_left_alone(collector):
    gc.disable()
    with fewer_collections():
        assert gc.get_threshold() == collector
        assert gc.get_freeze_count() == 0
    assert not gc.isenabled()

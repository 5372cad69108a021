"""The slider callbacks, called directly (ipywidgets would swallow their exceptions)."""

import time

import numpy as np

from kicklib import mocap
from kicklib.widgets import KickExplorer, TrackingExplorer, sweep


def test_tracking_explorer_updates_and_warm_starts(cmu_dir):
    explorer = TrackingExplorer(mocap.load_cmu_kick("10_06"))
    first = explorer.update(1e-3, 60)
    assert first.success and first.parameters["c"] == 1e-3
    t0 = time.perf_counter()
    nearby = explorer.update(10 ** -2.75, 60)       # one slider step: warm start
    elapsed = time.perf_counter() - t0
    assert nearby.success and nearby.stats["iterations"] < first.stats["iterations"]
    assert elapsed < 5.0                            # generous; the benchmark measures speed
    assert explorer.update(1e-3, 60) is first       # recalled, not re-solved
    other_grid = explorer.update(1e-3, 30)
    assert other_grid.N == 30 and other_grid.success
    fig = explorer.draw(first)
    assert "RMS hip" in fig._suptitle.get_text()
    widget = explorer.widget()
    assert len(widget.children) == 2


def test_kick_explorer_and_sweep():
    explorer = KickExplorer()
    sols = sweep(explorer.update, [10, 20, 30])
    assert [s.N for s in sols] == [10, 20, 30]
    assert np.ptp([s.tf for s in sols]) < 2e-3
    assert "tf =" in explorer.draw(sols[-1])._suptitle.get_text()

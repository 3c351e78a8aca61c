"""The coverage tracker: what the cleaning strip has covered, and windows onto it."""

import numpy as np
import pytest

from cleanbot.coverage.regions import Window
from cleanbot.coverage.tracker import CoverageTracker
from cleanbot.maps.grid import OccupancyGrid


def test_a_window_view_shares_the_cells_of_the_whole_tracker():
    grid = OccupancyGrid(np.zeros((20, 30), np.int8), 0.1)
    whole = CoverageTracker(grid, 0.3)
    view = whole.view(Window(r0=5, c0=10, h=8, w=12))
    assert view.cleaned.shape == (8, 12)
    # the robot drives along y = 0.95 m (row 9) from x = 1.0 to 2.0 m on the whole tracker
    whole.add_path(np.array([[1.0, 0.95], [2.0, 0.95]]))
    assert view.cleaned[9 - 5, 10 - 10 : 20 - 10].all()  # ... the view sees it
    assert view.coverage(np.ones((8, 12), bool)) == pytest.approx(
        whole.cleaned[5:13, 10:22].mean())
    # and what the view stamps lands in the whole tracker at the same map cells
    view.add_path(np.array([[1.95, 0.65], [1.95, 0.66]]))
    assert whole.cleaned[6, 19] and not whole.cleaned[6, 22]
    with pytest.raises(ValueError):
        whole.view(Window(r0=15, c0=0, h=8, w=4))

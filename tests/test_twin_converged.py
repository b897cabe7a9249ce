"""``EngineTwin.settle`` and ``steady_state``: convergence is judged per engine of a batch."""

import numpy as np

from dftwin.operating_point import OperatingPoint
from dftwin.twin import EngineTwin, steady_state


def test_converged_is_one_flag_per_point_of_the_batch():
    pts = [OperatingPoint("diesel", 50.0), OperatingPoint("gas", 90.0)]
    out = steady_state(pts)
    assert out["converged"].shape == (2,) and out["converged"].dtype == bool and out["converged"].all()


def test_a_cold_batch_cut_short_reports_which_points_did_not_settle():
    tw = EngineTwin([OperatingPoint("diesel", 50.0), OperatingPoint("gas", 90.0)])
    assert tw.settle(max_time=4.0) is False  # a cold start needs tens of seconds
    assert tw.converged.shape == (2,) and tw.converged.dtype == bool
    assert not np.all(tw.converged)

"""A batch twin that drops engines goes on exactly as the full batch; batches sharing a twin settle as alone."""

from __future__ import annotations

import numpy as np

from dftwin.ddmodel.doe import _solve, _solve_batches
from dftwin.operating_point import OperatingPoint
from dftwin.twin import EngineTwin

POINTS = [OperatingPoint("gas", 80.0), OperatingPoint("diesel", 45.0, 310.0), OperatingPoint("gas", 30.0, 300.0, gas_lhv=46.0),
          OperatingPoint("diesel", 95.0)]


def test_select_keeps_each_engine_on_its_own_trajectory():
    full = EngineTwin(POINTS)
    full.run(4.0, load=lambda t: np.array([80.0, 45.0, 30.0, 95.0]) * (1.0 if t < 2.0 else 0.9))
    full.select([2, 0])
    full.run(4.0, load=lambda t: np.array([30.0, 80.0]) * 0.9)
    alone = EngineTwin([POINTS[2], POINTS[0]])
    alone.run(4.0, load=lambda t: np.array([30.0, 80.0]) * (1.0 if t < 2.0 else 0.9))
    alone.run(4.0, load=lambda t: np.array([30.0, 80.0]) * 0.9)
    assert full.batch == 2 and [p.load for p in full.points] == [30.0, 80.0]
    np.testing.assert_array_equal(full.x, alone.x)
    for k, v in alone.outputs.items():
        np.testing.assert_array_equal(np.asarray(full.outputs[k]), np.asarray(v), err_msg=k)
    for a, b in zip(full._pids(), alone._pids()):
        np.testing.assert_array_equal(a.integral, b.integral)
        np.testing.assert_array_equal(a.d_state, b.d_state)


def test_batches_sharing_a_twin_stop_as_if_alone():
    """A batch that settles early leaves the twin; the values are those of the batch solved alone."""
    a = [OperatingPoint("diesel", 60.0), OperatingPoint("gas", 75.0, 305.0)]
    b = [OperatingPoint("gas", 40.0, 315.0, gvu_gas_pressure=5.96), OperatingPoint("diesel", 20.0, 300.0, 300.0)]
    together = _solve_batches([a, b])
    for batch, shared in zip((a, b), together):
        alone = _solve(batch)
        assert set(alone) == set(shared)
        for k in alone:
            np.testing.assert_array_equal(shared[k], alone[k], err_msg=k)

"""A cyclic suction table (issue 27: a 1-kHz loop that runs for hours): one table of two periods of a periodic
motion serves a run of any length, and the run is the one a table of the whole run gives."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from robosmc.controllers import SuctionController
from robosmc.errors import InvalidParameter
from robosmc.models import Perturbation, load
from robosmc.simulation import Plant, metrics, simulate
from robosmc.trajectories import Quintic, Sinusoid, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

ARM = load("lkc3")
UNC = ModelUncertainty.links(ARM, 0.05, payload=0.05)
CYCLE = Sinusoid(offset=(0.3, -0.2, 0.4), amplitude=(0.3, 0.3, 0.3), frequency=(1.0, 1.0, 2.0), duration=4.0,
                 period=1.0)


def test_a_cyclic_table_runs_as_a_table_of_the_whole_run_does():
    """Four periods: the cyclic controller (2 periods tabulated, the second read again) against one tabulated over
    the whole run (independent of the wrap): the same torques to 1e-9 N·m (the fixed-point cover's 1e-9 relative
    settles the rows to ~1e-12), the same certificate and metrics."""
    cyclic = SuctionController(UNC, CYCLE, bandwidth=20.0, period=1e-3, cyclic=True, sampling_delay=1e-3)
    whole = SuctionController(UNC, CYCLE, bandwidth=20.0, period=1e-3, horizon=4.0, sampling_delay=1e-3)
    assert cyclic.table.ticks in (2000, 5000) and whole.table.ticks == 4001
    plant = Plant(Perturbation.uniform(3, payload=0.03).apply(ARM), delay_samples=1)
    a, b = simulate(plant, cyclic, CYCLE, duration=4.0), simulate(plant, whole, CYCLE, duration=4.0)
    np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.signals["precision_bound"], b.signals["precision_bound"], rtol=1e-9)
    ma, mb = metrics(a), metrics(b)
    assert ma.violations_while_valid == mb.violations_while_valid == 0
    assert ma.certified_share == mb.certified_share
    np.testing.assert_allclose(ma.max_error, mb.max_error, rtol=1e-9)


@pytest.mark.long  # six periods tabulated and two 8-s runs (about 6 s): make test-long
def test_a_motion_at_rest_after_its_end_needs_no_more_than_its_table():
    """A stop-to-stop motion said to repeat every second comes to rest after 2.5 s: its last tabulated periods
    repeat (at rest), so the cyclic table is accepted, and it is exact: the same torques as the whole run's."""

    @dataclass(frozen=True)
    class Resting(Quintic):
        period: float = 1.0

    motion = Resting((0.1, 0.2, 0.3), (0.5, 0.1, 0.6), 2.5)
    cyclic = SuctionController(UNC, motion, bandwidth=20.0, period=1e-3, cyclic=True)
    whole = SuctionController(UNC, motion, bandwidth=20.0, period=1e-3, horizon=8.0)
    plant = Plant(ARM)
    np.testing.assert_allclose(simulate(plant, cyclic, motion, duration=8.0).tau,
                               simulate(plant, whole, motion, duration=8.0).tau, rtol=0, atol=1e-9)


def test_a_cyclic_table_is_refused_for_a_motion_that_does_not_repeat_and_the_advice_works():
    with pytest.raises(InvalidParameter, match=r"Sinusoid\(\.\.\., period=P\)") as refused:
        SuctionController(UNC, lkc_trajectory(), bandwidth=20.0, period=1e-3, cyclic=True)
    assert "horizon=" in str(refused.value)
    SuctionController(UNC, lkc_trajectory(), bandwidth=20.0, period=1e-3, horizon=3.0)  # the advice: tabulate it

    @dataclass(frozen=True)
    class Claimed(Sinusoid):  # says it repeats every second; at 0.7 Hz it does not
        def __post_init__(self):
            period = self.period
            object.__setattr__(self, "period", None)
            super().__post_init__()
            object.__setattr__(self, "period", period)

    with pytest.raises(InvalidParameter, match="does not repeat"):
        SuctionController(UNC, Claimed(offset=(0.3, -0.2, 0.4), amplitude=(0.2, 0.2, 0.2), frequency=(0.7,) * 3,
                                       period=1.0), bandwidth=20.0, period=1e-3, cyclic=True)
    with pytest.raises(InvalidParameter, match="whole cycles"):
        Sinusoid(offset=(0.0,), amplitude=(0.1,), frequency=(0.5,), period=1.5)
    with pytest.raises(InvalidParameter, match="no horizon"):
        SuctionController(UNC, CYCLE, bandwidth=20.0, period=1e-3, cyclic=True, horizon=2.0)


def test_a_scenario_asks_for_a_cyclic_table_with_two_keys():
    from robosmc.experiments.build import build
    from robosmc.experiments.scenario import validate

    scenario = validate({"duration": 30.0, "robot": {"model": "lkc3"},
                         "trajectory": {"kind": "sinusoid", "offset": [0.3, -0.2, 0.4], "amplitude": [0.3] * 3,
                                        "frequency": [1.0, 1.0, 2.0], "period": 1.0},
                         "controllers": [{"kind": "suction", "bandwidth": 20.0, "period": 0.001, "cyclic": True,
                                          "uncertainty": {"inertia": 0.05, "payload": 0.05}}]})
    (ctrl,) = build(scenario).controllers.values()
    assert ctrl.cycle == 1000 and ctrl.table.ticks in (2000, 5000)  # whatever the duration (30 s: 30001 ticks)

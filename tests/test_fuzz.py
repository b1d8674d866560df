"""The fuzzer of :mod:`tests.fuzzing` in the default suite: derandomised cases, every outcome ok or refused.

``make fuzz`` runs the long version (10,000 cases, with their reports) and prints the counts; here the runs
write no report.md/report.html (``--no-report``), which the report tests cover.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from . import fuzz_models
from .fuzzing import case, run_case


@settings(max_examples=50, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(seed=st.integers(0, 2**32 - 1))
def test_a_mutated_scenario_or_sweep_file_runs_or_is_refused_in_one_line(seed):
    name, raw = case(seed)
    command = "sweep" if name.startswith("sweep") else "run"
    with tempfile.TemporaryDirectory() as tmp:
        outcome, message = run_case(raw, Path(tmp), command=command, name=name if command == "sweep" else "case.toml",
                                    report=False)  # the reports are make fuzz's (issue 28, item 10)
    assert outcome in ("ok", "refused"), (seed, name, message, raw.decode("utf-8", "replace")[:2000])


def test_the_fuzzer_tells_a_bug_from_a_refusal(tmp_path, monkeypatch):
    """The harness itself: a valid file is ok, a bad one refused, an internal error unexpected."""
    import robosmc.experiments.run as run_module

    good = (b'duration = 0.01\n[robot]\nmodel = "planar2"\n[trajectory]\nkind = "quintic"\nstart = [0.0, 0.0]\n'
            b'end = [0.001, 0.001]\nduration = 0.01\n[[controllers]]\nkind = "pd"\nbandwidth = 10.0\nperiod = 0.001\n')
    folders = [tmp_path / k for k in "abc"]
    for f in folders:
        f.mkdir()
    assert run_case(good, folders[0]) == ("ok", "")
    outcome, message = run_case(b"duration = -1\n", folders[1])
    assert outcome == "refused" and "duration: must be > 0" in message
    monkeypatch.setattr(run_module, "simulate_scenario", lambda *a, **k: 1 / 0)
    outcome, message = run_case(good, folders[2])
    assert outcome == "unexpected" and "ZeroDivisionError" in message


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(seed=st.integers(0, 2**32 - 1))
def test_a_mutated_robot_file_loads_a_finite_model_or_is_refused_in_one_line(seed, tmp_path_factory):
    """:mod:`tests.fuzz_models`: a bundled URDF or MJCF with attribute values mutated (an inertia of 1e308 raised
    numpy's LinAlgError; a link whose <inertial> urdfdom could not read loaded massless)."""
    name, text = fuzz_models.case(seed)
    outcome, message = fuzz_models.load_case(name, text, tmp_path_factory.mktemp("model"))
    assert outcome in ("loaded", "refused"), (seed, name, message)

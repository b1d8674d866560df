"""Which ticks are certified (robosmc.simulation.certified), and the metrics read from them.

The mask is checked against a tick-by-tick state machine written here (a second algorithm: the module uses
cumulative sums), over random void, saturation and restart patterns; the metrics against counts made here from
that reference; and on closed-loop runs where a premise fails (a torque limit the controller was not told of).
Break-checked: a mask that voids only the marked tick itself (the old reading) fails the property test and the
saturation run (its ticks after the clip violate while "certified"); ignoring ``certificate_restart`` fails the
restart tests.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.controllers import SuctionController
from robosmc.models import load
from robosmc.simulation import Plant, SimulationResult, certified_ticks, metrics, simulate, void_causes
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty


def reference_mask(void, saturated, restart):
    """Tick by tick: a certificate begins at tick 0 and at each restart; a void mark or a saturated tick ends
    it, that tick included, until the next restart."""
    out, alive = [], True
    for k, (v, s, r) in enumerate(zip(void, saturated, restart)):
        if k == 0 or r:
            alive = True
        if v or s:
            alive = False
        out.append(alive)
    return np.array(out)


def synthetic(void, saturated, restart, error=None, bound=1.0):
    N = len(void)
    t, z = np.arange(N) * 1e-3, np.zeros((N, 1))
    e = z if error is None else np.asarray(error, dtype=float).reshape(N, 1)
    signals = {"precision_bound": z + bound, "certificate_void": np.asarray(void, float).reshape(N, 1),
               "certificate_restart": np.asarray(restart, float).reshape(N, 1)}
    return SimulationResult(t=t, q=e, qd=z, q_d=z, qd_d=z, tau=z, tau_applied=z, signals=signals, success=True,
                            message="", saturated=np.asarray(saturated, float))


flags = st.lists(st.tuples(st.booleans(), st.booleans(), st.booleans()), min_size=1, max_size=60)


@settings(max_examples=200, deadline=None)
@given(flags, st.lists(st.floats(0.0, 2.0), min_size=60, max_size=60))
def test_the_mask_and_the_violation_count_match_a_tick_by_tick_reference(pattern, errors):
    void, sat, restart = (np.array(c) for c in zip(*pattern))
    # sparse events, so that long certified stretches occur too
    void, sat = void & (np.arange(void.size) % 3 == 0), sat & (np.arange(sat.size) % 5 == 0)
    r = synthetic(void, sat, restart, error=errors[: void.size])
    want = reference_mask(void, sat, restart)
    np.testing.assert_array_equal(certified_ticks(r), want)
    m = metrics(r)
    assert m.violations_while_valid == int(np.sum(want & (np.array(errors[: void.size]) > 1.0)))
    assert m.certified_share == pytest.approx(want.mean())
    assert m.certificate_restarts == int(restart[1:].sum())
    assert len(m.certificate_void_causes) == len(void_causes(r))


def test_a_provisional_start_no_longer_hides_the_violations_of_a_later_certificate():
    """The issue's estimating run: void from t = 0 (a provisional design), a certificate from tick 3, a
    violation at tick 5. ``certificate_void_from = 0`` used to hide it (``violations_while_valid = 0``)."""
    void = [1, 1, 1, 0, 0, 0, 0]
    restart = [0, 0, 0, 1, 0, 0, 0]
    error = [0, 0, 0, 0, 0, 1.5, 0]
    m = metrics(synthetic(void, [0] * 7, restart, error=error))
    assert m.certificate_void_from == 0.0
    assert m.violations_while_valid == 1
    assert m.first_certified_at == pytest.approx(3e-3)
    assert m.certificate_restarts == 1
    assert m.certified_share == pytest.approx(4 / 7)
    assert [c["cause"] for c in m.certificate_void_causes] == ["controller"]


def test_a_void_certificate_is_not_revived_without_a_restart():
    m = metrics(synthetic([0, 1, 0, 0, 0], [0] * 5, [0] * 5, error=[0, 0, 2.0, 2.0, 0]))
    assert m.violations_while_valid == 0 and m.certified_share == pytest.approx(0.2)
    assert m.certificate_void_causes == [{"t": 1e-3, "joint": None, "cause": "controller"}]


@pytest.fixture(scope="module")
def saturated_run():
    """lkc3, the suction controller told nothing of torque limits; the plant clips joint 2 at 0.99x the
    command's peak on the free run."""
    arm, traj = load("lkc3"), lkc_trajectory()
    unc = ModelUncertainty.links(arm, 0.05)

    def ctrl():
        return SuctionController(unc, traj, bandwidth=20.0, period=1e-3, torque_limits=None)

    free = simulate(Plant(arm), ctrl(), traj, duration=1.0)
    limits = 10.0 * np.abs(free.tau).max(axis=0)  # far above what joints 1 and 3 ask for
    limits[1] = 0.99 * np.abs(free.tau[:, 1]).max()  # the start (gravity) asks for 0.975x
    return simulate(Plant(arm, torque_limits=limits), ctrl(), traj, duration=1.0, on_divergence="return")


def test_after_a_saturation_no_tick_is_certified_and_the_cause_names_the_joint(saturated_run):
    r = saturated_run
    m = metrics(r, settle_time=0.3)
    k = int(np.argmax(r.saturated > 0))
    assert r.saturated.any() and k > 0
    ok = certified_ticks(r)
    assert ok[:k].all() and not ok[k:].any()  # void from the first clipped tick to the end
    assert m.certificate_void_causes[0] == {"t": pytest.approx(r.t[k]), "joint": 2, "cause": "saturation"}
    # the run does leave its bound after the clip: read per tick from the controller's own marks (it was told
    # of no limit, so it marks nothing), those ticks would pass as certified and violating
    B, e = r.signals["precision_bound"], np.abs(r.e)
    marked_ok = r.signals["certificate_void"][:, 0] == 0
    assert np.any(marked_ok & np.any(e > B, axis=1)), "the run should violate after the clip"
    assert m.violations_while_valid == 0
    assert m.certified_share < 1.0 and m.certified_share_end == 0.0


def test_every_clean_run_is_certified_throughout():
    arm, traj = load("lkc3"), lkc_trajectory()
    unc = ModelUncertainty.links(arm, 0.05)
    r = simulate(Plant(unc.sample(np.random.default_rng(0))),
                 SuctionController(unc, traj, bandwidth=20.0, period=1e-3), traj, duration=0.5)
    m = metrics(r, settle_time=0.3)
    assert m.certified_share == 1.0 and m.certified_share_end == 1.0 and m.first_certified_at == 0.0
    assert m.violations_while_valid == 0 and m.certificate_void_causes == [] and m.certificate_restarts == 0


# ----- the delay premise's excess, absorbed by the sliding condition's margin η --------------------------------
def test_an_excess_over_the_delay_bound_is_covered_exactly_when_the_margin_absorbs_it():
    """``((I + Q) Δ)_i <= η_i`` with ``Δ = max(0, ratio - 1) δ̄``, by hand."""
    from robosmc.design.suction_core import excess_covered

    Q, eta, row = np.array([[0.0, 0.2], [0.3, 0.0]]), np.array([0.1, 0.1]), np.array([1.0, 1.0])
    assert excess_covered(np.array([1.05, 0.5]), row, Q, eta)  # Δ = (0.05, 0): (0.05, 0.015)
    assert not excess_covered(np.array([1.2, 0.5]), row, Q, eta)  # Δ = (0.2, 0): joint 1 at 0.2
    assert excess_covered(np.array([1.0, 1.09]), row, Q, eta)  # Δ = (0, 0.09): (0.018, 0.09)
    # the coupling counts: Δ = (0.08, 0) alone is covered, but Q_21 = 1.5 carries it to joint 2 at 0.12
    assert excess_covered(np.array([1.08, 1.0]), row, Q, eta)
    assert not excess_covered(np.array([1.08, 1.0]), row, np.array([[0.0, 0.0], [1.5, 0.0]]), eta)
    assert not excess_covered(np.array([1.01, 1.0]), row, np.zeros((0, 0)), eta)  # no Q: nothing covered
    assert excess_covered(np.array([0.9, 1.0]), row, np.zeros((2, 2)), eta)


def test_a_disturbance_jump_within_the_margin_no_longer_voids_and_a_tiny_margin_still_does(tmp_path):
    """``beyond-adaptive``'s lkc3 arm (a one-sample delay, a square-wave disturbance at its declared bound, the
    estimating controller): the jumps push the delay premise just past 1 at certified ticks; with the default
    η = 0.1 the excess is absorbed (the certificate goes on, every certified tick within its bound), with
    η = 1e-4 the first jump after the certificate began voids it."""
    from robosmc.controllers import EstimatingSuction
    from robosmc.experiments import beyond_adaptive

    _, unc, motion, plant, _, _ = beyond_adaptive.setting("lkc3", tmp_path, 1.0)

    def run(eta):
        ctrl = EstimatingSuction(unc, motion, bandwidth=20.0, period=1e-3, sampling_delay=1e-3,
                                 acceleration_max=200.0, eta=eta)
        return simulate(plant, ctrl, motion, duration=1.0)

    default, tiny = run(0.1), run(1e-4)
    ok = certified_ticks(default)
    assert np.any(ok & (default.signals["delay_premise_ratio"].max(axis=1) > 1.0))  # failed alone, absorbed
    m = metrics(default)
    assert m.certified_share > 0.85 and m.violations_while_valid == 0 and m.certificate_void_causes[1:] == []
    mt = metrics(tiny)
    assert [c["cause"] for c in mt.certificate_void_causes][1:2] == ["delay_premise"]
    assert mt.certified_share < m.certified_share and mt.violations_while_valid == 0


def test_the_reports_say_the_certificate_in_words_and_show_runs_made_to_leave_the_set_apart():
    """The runs table's "certified" cell and the list of runs made outside the declared set, from entries
    written here (a clean run, one ended by a saturation, one made to leave the set)."""
    from robosmc.experiments.tables import flagged_runs, run_columns, run_rows

    clean = {"name": "clean", "certified_share": 1.0, "violations_while_valid": 0, "certificate_void_causes": []}
    clipped = {"name": "clipped", "certified_share": 0.25, "violations_while_valid": 0,
               "certificate_void_causes": [{"t": 0.47, "joint": 2, "cause": "saturation"}]}
    outside = {"name": "outside (3x)", "expect_violation": True, "certified_share": 0.04, "violations_while_valid": 0,
               "certificate_void_causes": [{"t": 0.044, "joint": 2, "cause": "layer_exit"}]}
    summary = {"runs": [clean, clipped, outside, {"name": "pd", "certified_share": None}]}
    col = run_columns(summary).index("certified")
    cells = [row[col] for row in run_rows(summary)]
    assert cells == ["certified 100% of the ticks, 0 violations at certified ticks",
                     "certified 25% of the ticks, 0 violations at certified ticks; void from t = 0.47 s: saturation on "
                     "joint 2",
                     "certified 4% of the ticks, 0 violations at certified ticks; void from t = 0.044 s: layer exit on "
                     "joint 2",
                     "-"]
    assert flagged_runs(summary)["outside"] == [f"outside (3x): {cells[2]}"]

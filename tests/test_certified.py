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


def reference_mask(void, saturated, restart, exits=None, w=1):
    """Tick by tick: a certificate begins at tick 0 and at each restart; a void mark, a saturated tick or a layer
    exit ends it, that tick included; it is proven again at the tick that ends w + 1 ticks in a row with none of
    them, unless a layer exit happened since it began (then only a restart begins one)."""
    return reference_walk(void, saturated, restart, exits, w)[0]


def reference_walk(void, saturated, restart, exits=None, w=1):
    """:func:`reference_mask`, and how many certificates (begun or proven again) a broken tick ended."""
    exits = [False] * len(void) if exits is None else exits
    out, alive, exited, run, ended = [], True, False, 0, 0
    for k, (v, s, r, x) in enumerate(zip(void, saturated, restart, exits)):
        if k == 0 or r:
            alive, exited = True, False
        exited = exited or x
        if v or s or x:
            ended += alive
            alive, run = False, 0
        else:
            run += 1
            if not alive and not exited and run >= w + 1:
                alive = True
        out.append(alive and not (v or s or x))
    return np.array(out), ended


def synthetic(void, saturated, restart, error=None, bound=1.0, exits=None, window=1):
    N = len(void)
    t, z = np.arange(N) * 1e-3, np.zeros((N, 1))
    e = z if error is None else np.asarray(error, dtype=float).reshape(N, 1)
    signals = {"precision_bound": z + bound, "certificate_void": np.asarray(void, float).reshape(N, 1),
               "certificate_restart": np.asarray(restart, float).reshape(N, 1)}
    if exits is not None:
        signals["s_over_Phi"] = np.where(np.asarray(exits, bool), 2.0, 0.5).reshape(N, 1)
    return SimulationResult(t=t, q=e, qd=z, q_d=z, qd_d=z, tau=z, tau_applied=z, signals=signals, success=True,
                            message="", saturated=np.asarray(saturated, float),
                            meta={"controller": {"delay_window": window}})


flags = st.lists(st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans()), min_size=1, max_size=60)


@settings(max_examples=300, deadline=None)
@given(flags, st.lists(st.floats(0.0, 2.0), min_size=60, max_size=60), st.integers(1, 4))
def test_the_mask_and_the_violation_count_match_a_tick_by_tick_reference(pattern, errors, w):
    void, sat, restart, exits = (np.array(c) for c in zip(*pattern))
    # sparse events, so that long certified stretches (and proofs again) occur too
    k = np.arange(void.size)
    void, sat, exits, restart = void & (k % 3 == 0), sat & (k % 5 == 0), exits & (k % 11 == 0), restart & (k % 7 == 0)
    r = synthetic(void, sat, restart, error=errors[: void.size], exits=exits, window=w)
    want, ended = reference_walk(void, sat, restart, exits, w)
    np.testing.assert_array_equal(certified_ticks(r), want)
    m = metrics(r)
    assert m.violations_while_valid == int(np.sum(want & (np.array(errors[: void.size]) > 1.0)))
    assert m.certified_share == pytest.approx(want.mean())
    assert m.certificate_restarts == int(restart[1:].sum())
    assert len(m.certificate_void_causes) == ended == len(void_causes(r))
    assert m.final_bound == ([1.0] if want[-1] else None)  # the last tick's certificate, only where it holds


def test_a_provisional_start_no_longer_hides_the_violations_of_a_later_certificate():
    """The issue's estimating run: void from t = 0 (a provisional design), a certificate from tick 3, a
    violation at tick 5. ``certificate_void_from = 0`` used to hide it (``violations_while_valid = 0``)."""
    void = [1, 1, 1, 0, 0, 0, 0]
    restart = [0, 0, 0, 1, 0, 0, 0]
    error = [0, 0, 0, 0, 0, 1.5, 0]
    m = metrics(synthetic(void, [0] * 7, restart, error=error))
    assert m.final_bound == [1.0]  # the last tick is certified (a violation is counted; it ends nothing)
    assert m.certificate_void_from == 0.0
    assert m.violations_while_valid == 1
    assert m.first_certified_at == pytest.approx(3e-3)
    assert m.certificate_restarts == 1
    assert m.certified_share == pytest.approx(4 / 7)
    assert [c["cause"] for c in m.certificate_void_causes] == ["controller"]


def test_a_void_certificate_is_proven_again_after_a_clean_window_but_never_after_a_layer_exit():
    # a void mark at tick 1, w = 2: ticks 2, 3, 4 clean, proven again at 4
    r = synthetic([0, 1, 0, 0, 0, 0], [0] * 6, [0] * 6, error=[0, 0, 2.0, 2.0, 0, 0], exits=[0] * 6, window=2)
    m = metrics(r)
    assert certified_ticks(r).astype(int).tolist() == [1, 0, 0, 0, 1, 1]
    assert m.violations_while_valid == 0  # the errors at ticks 2-3 were not certified
    assert m.certificate_void_causes == [{"t": 1e-3, "joint": None, "cause": "controller", "until": 4e-3}]
    # the same with a layer exit at tick 2: void to the end, no proof again
    r = synthetic([0, 1, 0, 0, 0, 0], [0] * 6, [0] * 6, exits=[0, 0, 1, 0, 0, 0], window=2)
    assert certified_ticks(r).astype(int).tolist() == [1, 0, 0, 0, 0, 0]
    assert metrics(r).certificate_void_causes == [{"t": 1e-3, "joint": None, "cause": "controller", "until": None}]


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
    assert m.certificate_void_causes[0] == {"t": pytest.approx(r.t[k]), "joint": 2, "cause": "saturation",
                                            "until": None}  # it left its layer: never proven again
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


def test_a_disturbance_jump_at_its_bound_is_covered_by_the_delay_bound_whatever_the_margin(tmp_path):
    """``beyond-adaptive``'s lkc3 arm (a one-sample delay, a square-wave disturbance at its declared bound, the
    estimating controller): the jumps' part of ``u₀`` is in ``δ̄`` (theory §3.3), so the premise holds at every
    certified tick (measured 0.41-0.42; before, 1.005-1.011 at each jump, absorbed by η = 0.1 and voiding the
    certificate with η = 1e-4), and only the provisional phases are void, with either margin."""
    from robosmc.controllers import EstimatingSuction
    from robosmc.experiments import beyond_adaptive

    _, unc, motion, plant, _, _ = beyond_adaptive.setting("lkc3", tmp_path, 1.0)

    def run(eta):
        ctrl = EstimatingSuction(unc, motion, bandwidth=20.0, period=1e-3, sampling_delay=1e-3,
                                 acceleration_max=200.0, eta=eta)
        return simulate(plant, ctrl, motion, duration=1.0)

    for res in (run(0.1), run(1e-4)):
        ok = certified_ticks(res)
        ratio = res.signals["delay_premise_ratio"].max(axis=1)
        assert 0.2 < ratio[ok].max() <= 1.0  # checked, and held at every certified tick
        m = metrics(res)
        assert m.certified_share > 0.85 and m.violations_while_valid == 0
        assert [c["cause"] for c in m.certificate_void_causes] == ["provisional_design"]


def test_the_reports_say_the_certificate_in_words_and_show_runs_made_to_leave_the_set_apart():
    """The runs table's "certified" cell and the list of runs made outside the declared set, from entries
    written here (a clean run, one ended by a saturation, one made to leave the set)."""
    from robosmc.experiments.tables import flagged_runs, run_columns, run_rows

    clean = {"name": "clean", "certified_share": 1.0, "violations_while_valid": 0, "certificate_void_causes": []}
    clipped = {"name": "clipped", "certified_share": 0.25, "violations_while_valid": 0,
               "certificate_void_causes": [{"t": 0.47, "joint": 2, "cause": "saturation", "until": None}]}
    again = {"name": "again", "certified_share": 0.99, "violations_while_valid": 0,
             "certificate_void_causes": [{"t": 0.1, "joint": 4, "cause": "delay_premise", "until": 0.112}]}
    outside = {"name": "outside (3x)", "expect_violation": True, "certified_share": 0.04, "violations_while_valid": 0,
               "certificate_void_causes": [{"t": 0.044, "joint": 2, "cause": "layer_exit"}]}
    summary = {"runs": [clean, clipped, outside, again, {"name": "pd", "certified_share": None}]}
    col = run_columns(summary).index("certified")
    cells = [row[col] for row in run_rows(summary)]
    assert cells == ["certified 100% of the ticks, 0 violations at certified ticks",
                     "certified 25% of the ticks, 0 violations at certified ticks; void from t = 0.47 s: saturation on "
                     "joint 2",
                     "certified 4% of the ticks, 0 violations at certified ticks; void from t = 0.044 s: layer exit on "
                     "joint 2",
                     "certified 99% of the ticks, 0 violations at certified ticks; void from t = 0.1 s: delay premise "
                     "on joint 4, proven again at t = 0.112 s",
                     "-"]
    assert flagged_runs(summary)["outside"] == [f"outside (3x): {cells[2]}"]


def test_a_joint_range_the_run_reaches_voids_the_certificate_there_with_its_joint():
    """MuJoCo's puma560_dd, joint 3 moved to 0.2 mrad inside its range end (0.785 rad): unloaded, the arm stays
    inside (certified throughout); with 1 kg at the tip (declared) it overshoots to 0.788 rad, where the limit's
    constraint torque acts: void from that tick, the cause ``joint_limit`` on joint 3 (before, those ticks read
    certified). The recorded signal is the plant's range against the recorded positions, checked here by hand."""
    from robosmc.models import bundled_path, from_mjcf
    from robosmc.simulation import MujocoPlant
    from robosmc.trajectories import Quintic

    path = bundled_path("puma560_dd").with_name("mujoco_puma560_dd.xml")
    model = from_mjcf(path)
    home = np.array([0.0, -0.6, 0.3, 0.0, 0.4, 0.0])
    end = home.copy()
    end[2] = np.pi / 4 - 2e-4
    traj = Quintic(tuple(home), tuple(end), 0.5)
    ctrl = SuctionController(ModelUncertainty.links(model, 0.05, payload=1.0), traj, bandwidth=20.0, period=1e-3,
                             surface="plain", horizon=1.0)
    runs = [simulate(MujocoPlant(path, timestep=1e-3, payload=m, tip_body=model.tip_frame), ctrl, traj,
                     duration=1.0) for m in (0.0, 1.0)]
    free, loaded = runs
    assert not free.signals["plant_joint_limit"].any() and certified_ticks(free).all()
    beyond = loaded.q[:, 2] > np.pi / 4
    np.testing.assert_array_equal(loaded.signals["plant_joint_limit"][:, 2] > 0, beyond)
    k = int(np.argmax(beyond))
    assert beyond.any() and not certified_ticks(loaded)[k:].any() and certified_ticks(loaded)[:k].all()
    assert [(c.cause, c.joint, c.t) for c in void_causes(loaded)] == [("joint_limit", 3, loaded.t[k])]


def test_a_joint_range_alone_voids_the_mask_from_its_tick():
    """Nothing else broken: the plant's range acting at tick 3 ends the certificate there (joint 2)."""
    res = synthetic([0] * 6, [0] * 6, [0] * 6)
    engaged = np.zeros((6, 2))
    engaged[3, 1] = 1.0
    res.signals["plant_joint_limit"] = engaged
    assert certified_ticks(res).astype(int).tolist() == [1, 1, 1, 0, 0, 1]  # proven again after w + 1 = 2 ticks
    assert [(c.cause, c.joint, c.until) for c in void_causes(res)] == [("joint_limit", 2, 5e-3)]

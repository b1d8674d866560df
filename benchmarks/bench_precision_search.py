"""The precision search on every fixed-base arm of ``example-robot-data`` (issue 26's numbers).

Per arm: links ±10%, a 0-0.5 kg payload at the tip, the file's friction
modelled (±25%), a quintic motion of +0.3 rad on every joint in 1.5 s from
the arm's home pose (``robosmc.models.third_party.HOME``), the plant a
0.25-kg payload inside that set. ``search_designs`` for 0.01 rad on every
joint at 1, 2 and 4 kHz (motion as given, full structure, 2 workers); its
time is printed next to the baseline measured in the same run, one
``bandwidth_for_precision`` at 1 kHz (one option's design). Where an
option meets 0.01 rad, its scenario file is run (our plant) and the run's
own certificate and error are printed: a search whose answer does not
certify when run counts against it. Where none does but on-line estimation
meets it (the search offers it where the declaration bounds no friction),
that answer's file is run too, and the time from which its certificate stays
within 0.01 rad is printed: counted apart, since its first ticks are void.

    python benchmarks/bench_precision_search.py [ARM ...]
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from robosmc.design import bandwidth_for_precision
from robosmc.experiments.build import build_robot, build_trajectory, build_uncertainty
from robosmc.experiments.precision_search import search_designs
from robosmc.experiments.run import run_scenario
from robosmc.experiments.scenario import load_scenario, validate
from robosmc.models.third_party import HOME, ROBOTS
from robosmc.uncertainty import UncertaintyTooLarge

PRECISION, RATES = 0.01, (1000.0, 2000.0, 4000.0)


def scenario(arm: str) -> dict:
    home = HOME[arm]
    return validate({
        "name": f"{arm} search", "duration": 2.0, "settle_time": 0.3, "robot": {"example": arm},
        "trajectory": {"kind": "quintic", "start": home, "end": [q + 0.3 for q in home], "duration": 1.5},
        "plant": {"payload": 0.25},
        "controllers": [{"kind": "suction", "bandwidth": 20.0, "period": 1e-3,
                         "uncertainty": {"kind": "links", "inertia": 0.1, "payload": 0.5}}]})


def one_design(sc: dict) -> float | None:
    """The baseline: one option's design (``bandwidth_for_precision`` at 1 kHz), seconds; ``None`` when the
    declaration is refused (at once: no λ is searched)."""
    model = build_robot(sc["robot"], sc["plant"])
    traj = build_trajectory(sc["trajectory"], model)
    unc = build_uncertainty(sc["controllers"][0]["uncertainty"], model)
    t = time.perf_counter()
    try:
        bandwidth_for_precision(unc, traj, PRECISION, period=1e-3, tolerance=1e-2)
    except UncertaintyTooLarge:
        return None
    return time.perf_counter() - t


def main(arms) -> None:
    rows = []
    for arm in arms:
        sc = scenario(arm)
        base = one_design(sc)
        t = time.perf_counter()
        r = search_designs(sc, PRECISION, rates=RATES, slower=[1.0], workers=2)
        took = time.perf_counter() - t
        row = {"arm": arm, "n": len(HOME[arm]), "search_s": took, "one_design_s": base,
               "meets": not r.impossible, "nearest": r.options[0].line(),
               "declaration": r.declaration.declaration if r.declaration is not None and r.declaration.meets
               else None,
               "faster": None if r.faster is None else r.faster.rate}
        e = r.estimated
        row["estimated"] = None if e is None else {"meets": e.meets, "within_from": e.run.get("within_from"),
                                                    "first_certified_at": e.run["first_certified_at"],
                                                    "certificate": max(e.certificate or [float("nan")])}
        if r.impossible and e is not None and e.meets:
            row["estimated"].update(_run_written(r))
        if not r.impossible:
            with tempfile.TemporaryDirectory() as out:
                path = r.write(Path(out) / "options", top=1)[0]
                done = run_scenario(load_scenario(path), Path(out) / "run", report=False)
                summary = json.loads(done.read_text())
            run = summary["runs"][0]
            row.update(rate=r.certified[0].rate, bound=float(np.max(run["predicted_bound"])),
                       error=float(np.max(run["max_error_after_settle"])), certified=run["certified_share"],
                       violations=run["violations_while_valid"], undeclared=len(run["undeclared"]))
        rows.append(row)
        print(json.dumps(row), flush=True)
    met = [r for r in rows if r["meets"]]
    ok = [r for r in met if r["bound"] <= PRECISION and r["certified"] == 1.0 and r["violations"] == 0]
    print(f"\n{len(met)} of {len(rows)} arms: a design meeting {PRECISION} rad at 1-4 kHz; its run certified it "
          f"on {len(ok)} of them")
    est = [r for r in rows if not r["meets"] and r["estimated"] and r["estimated"]["meets"]]
    held = [r for r in est if r["estimated"]["rerun_within"] and r["estimated"]["rerun_violations"] == 0]
    print(f"{len(est)} more with on-line estimation (within {PRECISION} rad from a time on, every plant tried); "
          f"its file, run again, held it on {len(held)} of them")
    print("| arm | n | search (s) | one design (s) | ratio | best | run: certificate (rad) | measured (rad) | "
          "certified |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        tail = (f"{r['rate']:g} Hz | {r['bound']:.4g} | {r['error']:.3g} | {100 * r['certified']:.0f}%"
                if r["meets"] else _estimated(r) if r["estimated"] and r["estimated"]["meets"] else
                f"IMPOSSIBLE ({_advice(r)}) | | |")
        base = r["one_design_s"]
        ratio = "refused" if base is None else f"{r['search_s'] / base:.1f}"
        print(f"| {r['arm']} | {r['n']} | {r['search_s']:.1f} | {'-' if base is None else f'{base:.1f}'} | "
              f"{ratio} | {tail} |")


def _run_written(r) -> dict:
    """The estimating answer's written file, run again on the scenario's plant: whether every tick from its
    ``within_from`` on is certified within the precision, its violations, and its largest error after settling."""
    from robosmc.experiments.run import simulate_scenario
    from robosmc.simulation.certified import certified_ticks

    with tempfile.TemporaryDirectory() as out:
        sc = load_scenario(r.write(Path(out) / "options", top=1)[0])
    results, entries, _ = simulate_scenario(sc)
    (res,), (e,) = results.values(), entries.values()
    ok, bound = certified_ticks(res), res.signals["precision_bound"]
    late = res.t >= r.estimated.run["within_from"] - 1e-9
    return {"rerun_within": bool(ok[late].all() and np.all(bound[late] <= PRECISION)),
            "rerun_violations": e["violations_while_valid"],
            "rerun_error": float(np.max(e["max_error_after_settle"])),
            "rerun_final": float(np.max(bound[-1]))}


def _estimated(r: dict) -> str:
    e = r["estimated"]
    return (f"on-line estimation (within from {e['within_from']:.3g} s; first certified at "
            f"{e['first_certified_at']:.3g} s) | {e['rerun_final']:.4g} (final) | {e['rerun_error']:.3g} | "
            f"{'held' if e['rerun_within'] and e['rerun_violations'] == 0 else 'NOT HELD'} from then")


def _advice(r: dict) -> str:
    said = []
    if r["faster"]:
        said.append(f"meets at {r['faster']:g} Hz")
    if r["declaration"]:
        said.append(f"meets with {r['declaration']:.3g}x the declaration")
    return "; ".join(said) or "no advice meets it"


if __name__ == "__main__":
    main(sys.argv[1:] or list(ROBOTS))

"""Where the certificate's slack is (issue 26 item 3): the rigorous bounds of ``closed_loop`` against the plants.

Per arm of ``reproduce certificates`` (its declaration: links ±5% and the arm's payload), at 13 states of the
desired motion: the bounds ``Q_ii`` (on ``|R⁻¹R̂ - I|_ii``), ``β_i^min`` and ``dh_i`` (on ``|R⁻¹Δh|_i``)
against the same quantity of the true perturbed Pinocchio models, at every vertex of the box and at
``--draws`` uniform draws inside it (the largest over both; a draw beyond every vertex is counted and
printed). Printed per joint: the bound's largest value over the states against the plants' (what a
certificate over the motion feels; 1 = tight), and the largest ratio at one state (where a small true value
makes it large).

    python benchmarks/slack_of_bounds.py [ARM ...] [--draws N]
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
from pathlib import Path

import numpy as np

from robosmc.design.bounds import closed_loop
from robosmc.experiments import certificates as C
from robosmc.models import Perturbation
from robosmc.uncertainty import ModelUncertainty


def plants(model, r: float, payload: float, draws: int, seed: int = 0):
    """The box's vertices (each link's factor ``1 ± r``, the payload 0 or its maximum), then ``draws`` inside."""
    n = model.n
    corners = [np.array(c) for c in itertools.product((-1.0, 1.0), repeat=n + 1)]
    rng = np.random.default_rng(seed)
    inner = [rng.uniform(-1.0, 1.0, n + 1) for _ in range(draws)]
    out = []
    for c in corners + inner:
        f = 1 + r * c[:n]
        p = Perturbation.uniform(n, mass=f, inertia=f)
        out.append(Perturbation(p.mass, p.com, p.inertia, p.length, payload * (1 + c[n]) / 2,
                                p.payload_offset).apply(model))
    return out, len(corners)


def measure(name: str, draws: int) -> None:
    model, _, traj = C.arm(name, Path(tempfile.mkdtemp()))
    n = model.n
    unc = ModelUncertainty.links(model, C.LINKS, payload=C.PAYLOAD[name])
    nominal = unc.nominal
    models, vertices = plants(model, C.LINKS, C.PAYLOAD[name], draws)
    ratio = {"Q_ii": np.zeros(n), "1 - beta_min": np.zeros(n), "dh": np.zeros(n)}
    at = {k: np.zeros(n) for k in ratio}
    peak = {k: [np.zeros(n), np.zeros(n)] for k in ratio}  # the bound's and the plants' largest over the states
    least = {k: np.full(n, np.inf) for k in ratio}  # below 1: a plant beyond its bound (the bounds are rigorous)
    inside_beyond = 0
    for t in np.linspace(0.0, traj.duration, 13):
        q, qd, _ = traj.evaluate(t)
        b = closed_loop(unc, q, qd)
        R_hat, h_hat = nominal.mass_matrix(q), nominal.bias(q, qd)
        M = np.array([np.linalg.solve(m.mass_matrix(q), R_hat) for m in models])  # R⁻¹R̂ per plant
        dh = np.abs([np.linalg.solve(m.mass_matrix(q), h_hat - m.bias(q, qd)) for m in models])
        diag = np.abs(np.diagonal(M, axis1=1, axis2=2) - 1.0)
        inside_beyond += int(np.sum(dh[vertices:].max(axis=0) > dh[:vertices].max(axis=0) * (1 + 1e-9)))
        true = {"Q_ii": diag.max(axis=0), "1 - beta_min": 1.0 - np.diagonal(M, axis1=1, axis2=2).min(axis=0),
                "dh": dh.max(axis=0)}
        bound = {"Q_ii": np.diag(b.Q), "1 - beta_min": 1.0 - b.beta_min, "dh": b.dh}
        for k in ratio:
            peak[k] = [np.maximum(peak[k][0], bound[k]), np.maximum(peak[k][1], true[k])]
            r = bound[k] / np.maximum(true[k], 1e-300)
            least[k] = np.minimum(least[k], np.where(true[k] > 1e-12, r, np.inf))
            worse = r > ratio[k]
            ratio[k] = np.where(worse, r, ratio[k])
            at[k] = np.where(worse, t, at[k])
    print(f"{name} (n = {n}, payload {C.PAYLOAD[name]} kg; {vertices} vertices, {draws} draws inside; "
          f"joint-state pairs where a draw exceeds every vertex on dh: {inside_beyond})")
    for k in ratio:
        over = ", ".join(f"{b:.3g}/{p:.3g} = {b / p:.2f}" for b, p in zip(*peak[k]))
        cells = ", ".join(f"{x:.2f} (t={s:.2f})" for x, s in zip(ratio[k], at[k]))
        held = "held" if np.all(least[k] >= 1.0 - 1e-9) else "EXCEEDED by a plant"  # (1e-9: rounding, where exact)
        print(f"  {k:>12}: over the motion {over}\n  {'':>12}  at one state, at most {cells}\n"
              f"  {'':>12}  the bound {held} at every state: least ratio {np.min(least[k]):.10f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="*", default=["finger_edu", "so100", "so101", "panda"])
    parser.add_argument("--draws", type=int, default=200)
    args = parser.parse_args()
    for name in args.arms:
        measure(name, args.draws)


if __name__ == "__main__":
    main()

"""Figures readable at a glance: one panel per joint, units on every axis.

Each function takes labelled results and writes a PNG; nothing is
recomputed from the model, only what the run recorded is drawn.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .simulation import SimulationResult, certified_ticks  # noqa: E402


def _positive(y: np.ndarray) -> np.ndarray:
    """``y`` for a log axis: exact zeros (``e(0) = 0`` on a trajectory that starts at the robot) left out as
    gaps, so that the axis spans the data instead of reaching down to a floor."""
    y = np.asarray(y, float)
    return np.where(y > 0, y, np.nan)


def _panels(n: int, title: str):
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 1.0), sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes[:, 0]


def _finish(fig, axes, path: Path) -> Path:
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_tracking_errors(results: Mapping[str, SimulationResult], path: str | Path, *,
                         title: str = "Tracking error",
                         unit: str = "mrad", scale: float = 1e3, labels: list[str] | None = None) -> Path:
    """Joint errors ``q - q_d`` against time, one panel per joint, one line per run.

    A controller's ``"precision_bound"`` signal, when recorded, is drawn as a
    dashed envelope in the same colour, with gaps where no tick is certified
    (:func:`~robosmc.simulation.certified_ticks`: a premise failed since the
    certificate began, so nothing is guaranteed there). ``labels`` names the panels' y axes
    (default ``e1 (unit)``, ``e2 (unit)``, ...).

    Parameters
    ----------
    results : mapping of str to SimulationResult
        The runs, by label.
    path : str or Path
        The PNG file.
    title : str
        Figure title.
    unit : str
        Unit of the error axis.
    scale : float
        Factor from rad to that unit.
    labels : sequence of str or None
        One per joint.
    """
    first = next(iter(results.values()))
    fig, axes = _panels(first.q.shape[1], title)
    for k, (label, r) in enumerate(results.items()):
        colour = f"C{k}"
        for i, ax in enumerate(axes):
            ax.plot(r.t, scale * r.e[:, i], color=colour, lw=1.0, label=label)
            bound = r.signals.get("precision_bound")
            certified = certified_ticks(r)
            if bound is not None and certified is not None:
                # nothing is guaranteed at a tick that is not certified (a premise failed since the certificate
                # began): no envelope there
                bound = np.where(certified[:, None], bound, np.nan)
                ax.plot(r.t, scale * bound[:, i], color=colour, lw=0.8, ls="--")
                ax.plot(r.t, -scale * bound[:, i], color=colour, lw=0.8, ls="--")
    for i, ax in enumerate(axes):
        ax.set_ylabel(labels[i] if labels else f"e{i + 1} ({unit})")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.grid(alpha=0.3)
    return _finish(fig, axes, Path(path))


def plot_torques(results: Mapping[str, SimulationResult], path: str | Path, *,
                 title: str = "Commanded torque") -> Path:
    """Commanded joint torques against time, one panel per joint, one line per run.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        The runs, by label.
    path : str or Path
        The PNG file.
    title : str
        Figure title.
    """
    first = next(iter(results.values()))
    fig, axes = _panels(first.q.shape[1], title)
    for k, (label, r) in enumerate(results.items()):
        for i, ax in enumerate(axes):
            ax.plot(r.t, r.tau[:, i], color=f"C{k}", lw=1.0, label=label)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"tau{i + 1} (N m)")
        ax.grid(alpha=0.3)
    return _finish(fig, axes, Path(path))


def plot_error_norm(results: Mapping[str, SimulationResult], path: str | Path, *,
                    title: str = "Tracking error norm") -> Path:
    """``‖q - q_d‖`` against time on a log scale, one line per run.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        The runs, by label.
    path : str or Path
        The PNG file.
    title : str
        Figure title.
    """
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for k, (label, r) in enumerate(results.items()):
        ax.semilogy(r.t, _positive(np.linalg.norm(r.e, axis=1)), color=f"C{k}", lw=1.0, label=label)
    ax.set_title(title)
    ax.set_ylabel("|e| (rad)")
    ax.grid(alpha=0.3, which="both")
    return _finish(fig, np.array([ax]), Path(path))


def plot_sliding_variables(result: SimulationResult, path: str | Path, *, title: str, channel: int = 0) -> Path:
    """One run of a sliding controller: ``s`` with ``±Φ``, the s-trajectory ``s/Φ``, and ``u``.

    S85 §2.3.2, Remark 5: ``s/Φ`` is the compact descriptor of the closed
    loop; it stays within ±1 while the uncertainty assumptions hold.

    Parameters
    ----------
    result : SimulationResult
        A sliding controller's run.
    path : str or Path
        The PNG file.
    title : str
        Figure title.
    channel : int
        Which channel.
    """
    sig = result.signals
    t = result.t
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    fig.suptitle(title)
    axes[0].plot(t, sig["s"][:, channel], lw=0.8, label="s")
    if np.any(sig["Phi"][:, channel] > 0):
        axes[0].plot(t, sig["Phi"][:, channel], "k--", lw=0.8, label="±Φ")
        axes[0].plot(t, -sig["Phi"][:, channel], "k--", lw=0.8)
    axes[0].set_ylabel("s")
    if "s_over_Phi" in sig:
        axes[1].plot(t, sig["s_over_Phi"][:, channel], lw=0.8, color="C1", label="s/Φ")
        for y in (-1, 1):
            axes[1].axhline(y, color="k", ls="--", lw=0.8)
        axes[1].set_ylabel("s / Φ")
    else:
        axes[1].plot(t, np.sign(sig["s"][:, channel]), lw=0.5, color="C1", label="sgn s (switched law)")
        axes[1].set_ylabel("sgn s")
    axes[2].plot(t, result.tau[:, channel], lw=0.6, color="C2", label="u (commanded)")
    axes[2].set_ylabel("u")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def plot_boundary_layers(result: SimulationResult, path: str | Path, *, title: str) -> Path:
    """A manipulator run of a suction controller: ``s_i/Φ_i`` (with ±1), ``Φ_i(t)`` and ``τ_i``, all joints.

    S85 §2.3.2, Remark 5: ``s/Φ`` within ±1 means the declared uncertainty
    held; Φ shows how the uncertainty evolves along the trajectory.

    Parameters
    ----------
    result : SimulationResult
        A sliding controller's run.
    path : str or Path
        The PNG file.
    title : str
        Figure title.
    """
    sig = result.signals
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    fig.suptitle(title)
    for i in range(sig["s"].shape[1]):
        axes[0].plot(result.t, sig["s_over_Phi"][:, i], lw=0.8, label=f"joint {i + 1}")
        axes[1].plot(result.t, sig["Phi"][:, i], lw=0.8)
        axes[2].plot(result.t, result.tau[:, i], lw=0.8)
    for y in (-1, 1):
        axes[0].axhline(y, color="k", ls="--", lw=0.8)
    axes[0].set_ylabel("s / Φ")
    axes[1].set_ylabel("Φ (rad/s)")
    axes[2].set_ylabel("τ (N m)")
    axes[0].legend(fontsize=7, ncol=3, loc="upper right")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _finish(fig, axes, Path(path))


def plot_signal_norm(results: Mapping[str, SimulationResult], signal: str, path: str | Path, *,
                     level: float | None,
                     ylabel: str, title: str) -> Path:
    """A recorded scalar signal (e.g. ``"s_norm"``) against time per run, with a dashed target ``level``; a run
    that does not record it (another controller's) is left out and the legend says so.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        The runs, by label.
    signal : str
        A recorded signal.
    path : str or Path
        The PNG file.
    level : float or None
        A horizontal reference line.
    ylabel : str
        Axis label.
    title : str
        Figure title.
    """
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for k, (label, r) in enumerate(results.items()):
        if signal in r.signals:
            ax.semilogy(r.t, _positive(r.signals[signal][:, 0]), color=f"C{k}", lw=1.0, label=label)
        else:
            ax.plot([], [], color=f"C{k}", lw=1.0, label=f"{label} (records no {signal})")
    if level is not None:
        ax.axhline(level, color="k", ls="--", lw=0.8)
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")
    return _finish(fig, np.array([ax]), Path(path))


def _axis_order(x) -> tuple:
    """Sort key of an axis value: numbers by value (first), anything else by its text."""
    if isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(float(x)):
        return (0, float(x), "")
    return (1, 0.0, json.dumps(x, sort_keys=True, default=str))


def plot_sweep(rows: list[dict], out: Path, *, name: str = "sweep.png", title: str = "sweep") -> Path | None:
    """``out/name``: max |e| against the first axis, mean and range over draws, per controller.

    Parameters
    ----------
    rows : list of dict
        The sweep table's rows.
    out : Path
        The output directory.
    name : str
        The PNG file's name.
    title : str
        The figure's title.
    """
    ok = [r for r in rows if not r["failed"]]
    if not ok:
        return None
    first = sorted(json.loads(ok[0]["point"]))
    if not first:
        return None
    axis = first[0]
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, ctrl in enumerate(sorted({r["controller"] for r in ok})):
        by = {}
        for r in ok:
            if r["controller"] == ctrl:
                x = json.loads(r["point"])[axis]
                by.setdefault(x, []).append(np.inf if r["diverged"] else max(r["max_error"]))
        keys = sorted(by, key=_axis_order)
        numeric = all(_axis_order(x)[0] == 0 for x in keys)  # else one position per value, labelled
        xs = [float(x) for x in keys] if numeric else list(range(len(keys)))
        mean = [np.mean(by[x]) for x in keys]
        lo = [np.min(by[x]) for x in keys]
        hi = [np.max(by[x]) for x in keys]
        ax.semilogy(xs, mean, "o-", color=f"C{k}", label=ctrl)
        ax.fill_between(xs, lo, hi, color=f"C{k}", alpha=0.2)
        if not numeric:
            ax.set_xticks(xs, [str(x)[:20] for x in keys])
    ax.set_xlabel(axis)
    ax.set_ylabel("max |e| (rad), mean and range over draws")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return out / name


def plot_fig5(out: Path, curves: dict, levels, *, name: str = "fig5.png",
              title: str = "Slotine 1985, Fig. 5: tracking precision against parametric uncertainty") -> None:
    """Slotine's Fig. 5 (``name``: max and RMS error against the uncertainty level) and the crossing
    point against λ (``fig5_lambda.png``), from the curves of ``s85-fig5``.

    Parameters
    ----------
    out : Path
        The output directory.
    curves : dict
        The curves of ``s85-fig5``'s summary.
    levels : sequence of float
        The uncertainty levels.
    name : str
        The first figure's file name.
    title : str
        Its title.
    """
    x = 100 * np.asarray(levels)
    keys = [k for k in curves if k.startswith("puma560_dd")][:1] + [k for k in curves if k.startswith("puma560 ")]
    fig, axes = plt.subplots(2, len(keys), figsize=(6 * len(keys), 7), squeeze=False, sharex=True)
    for col, key in enumerate(keys):
        c = curves[key]
        for row, (metric, ylabel) in enumerate((("max", "max joint error (rad)"), ("rms",
                                                                                   "RMS joint error (rad)"))):
            ax = axes[row, col]
            for k, (ctrl, label) in enumerate((("computed-torque", "I: computed torque, 6-DOF model"),
                                               ("suction", "II: suction, 2 x 3-DOF models"),
                                               ("suction-full", "II': suction, full 6-DOF model"))):
                if ctrl not in c:
                    continue
                y = np.array([np.nan if v is None else v for v in c[ctrl][f"mean_{metric}_error"]], dtype=float)
                ax.plot(x, y, "o-", color=f"C{k}", label=label)
                if metric == "max":  # the spread across draws
                    lo = np.array([np.nan if v is None else v for v in c[ctrl]["min_max_error"]], dtype=float)
                    hi = np.array([np.nan if v is None else v for v in c[ctrl]["max_max_error"]], dtype=float)
                    ax.fill_between(x, lo, np.minimum(hi, 10 * np.nanmax(y[np.isfinite(y)], initial=1)),
                                    color=f"C{k}", alpha=0.2)
            if c["crossing_point"] is not None and metric == "max":
                ax.axvline(100 * c["crossing_point"], color="k", ls="--", lw=0.8,
                           label=f"alpha = {100 * c['crossing_point']:.1f}%")
            ax.set_yscale("log")
            ax.set_ylabel(f"{ylabel}, mean over draws")
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=8)
            if row == 0:
                ax.set_title(key, pad=28)
                _paper_axis(ax, x, c.get("average_relative_error"))
            else:
                ax.set_xlabel("inertia uncertainty: half-width r of the draws (%)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    _plot_alpha_against_lambda(out, curves, x)


def _paper_axis(ax, x: np.ndarray, average_error) -> None:
    """A top axis with the paper's x-axis at each level: the drawn plants' average relative parameter error."""
    if not average_error or any(a is None for a in average_error):
        return
    top = ax.twiny()
    top.set_xlim(ax.get_xlim())
    top.set_xticks(x, [f"{100 * a:.0f}" for a in average_error], fontsize=8)
    top.set_xlabel("average relative parameter error (%), mean over draws", fontsize=8)


def _plot_alpha_against_lambda(out: Path, curves: dict, x: np.ndarray) -> None:
    """``fig5_lambda.png``: suction over computed torque per λ; where it crosses 1 is α."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, key in enumerate(kk for kk in curves if kk.startswith("puma560_dd")):
        c = curves[key]
        d = np.array([np.nan if (a is None or b is None) else a / b for a, b in
                      zip(c["suction"]["mean_max_error"], c["computed-torque"]["mean_max_error"])], dtype=float)
        a = c["crossing_point"]
        ax.plot(x, d, "o-", color=f"C{k}", label=f"{key}, alpha = " + ("none" if a is None else f"{100 * a:.1f}%"))
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("inertia uncertainty (%)")
    ax.set_ylabel("suction / computed torque (mean max error)")
    ax.set_title("The crossing point moves left as the allowed bandwidth grows")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig5_lambda.png", dpi=110)
    plt.close(fig)


def plot_tightness(tightness: dict, path: Path) -> Path:
    """Per arm and joint, the worst in-box plant's error over the certificate (bars) and the median (dots).

    Parameters
    ----------
    tightness : dict
        Per arm, ``{"worst_per_joint": [...], "median_per_joint": [...]}`` or ``None``.
    path : Path
        The PNG file.
    """
    arms = [a for a, t in tightness.items() if t]
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(arms) + 3), 4))
    x0 = 0
    ticks, labels = [], []
    for k, a in enumerate(arms):
        w, m = tightness[a]["worst_per_joint"], tightness[a]["median_per_joint"]
        xs = x0 + np.arange(len(w))
        ax.bar(xs, w, color=f"C{k}", alpha=0.7, label=f"{a}: worst")
        ax.plot(xs, m, "k.", ms=6)
        ticks += list(xs)
        labels += [f"{a} {j + 1}" for j in range(len(w))]
        x0 += len(w) + 1
    ax.set_xticks(ticks)
    ax.set_xticklabels(labels, rotation=90, fontsize=7)
    ax.axhline(0.3, color="k", lw=0.8, ls="--", label="30%")
    ax.set_ylabel("max over t of |e(t)| / B(t) (in-box plants)")
    ax.set_title("How much of its certificate each joint uses (dots: median plant)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_estimated_interval(t: np.ndarray, lower: np.ndarray, upper: np.ndarray, truth: np.ndarray,
                            path: str | Path,
                            *, title: str, ylabel: str, events=()) -> Path:
    """An estimated interval against time (shaded) with the true value (a line) and dotted event times.

    Parameters
    ----------
    t : (N,) array
        Times (s).
    lower, upper, truth : (N,) arrays
        The interval's ends and the truth at each time (one unit, ``ylabel``).
    path : str or Path
        The PNG file.
    title, ylabel : str
    events : sequence of float
        Times drawn as dotted vertical lines (a payload picked up).
    """
    fig, axes = _panels(1, title)
    ax = axes[0]
    ax.fill_between(t, lower, upper, color="tab:blue", alpha=0.3, step="post", label="estimated set")
    ax.plot(t, truth, color="k", lw=1.2, label="truth")
    for e in events:
        ax.axvline(e, color="tab:red", ls=":", lw=1.0)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    return _finish(fig, axes, Path(path))


def plot_identified_boxes(boxes: dict, path: str | Path) -> Path:
    """Per arm (a panel each), every direction's identified interval after 1, 2, ... logs (bars, in the prior's
    coordinate ``x``, ``[-1, 1]``) and the truth (a black tick): a box that loses the truth shows at a glance.

    Parameters
    ----------
    boxes : dict
        Per arm, ``{"labels": [...], "lower": [[...] per log count], "upper": [...], "truth": [...]}``.
    path : str or Path
        The PNG file.
    """
    arms = list(boxes)
    fig, axes = plt.subplots(len(arms), 1, figsize=(11, 3.2 * len(arms)), squeeze=False)
    for ax, arm in zip(axes[:, 0], arms):
        b = boxes[arm]
        m, counts = len(b["labels"]), len(b["lower"])
        width = 0.8 / counts
        for k in range(counts):
            lo, hi = np.array(b["lower"][k]), np.array(b["upper"][k])
            xs = np.arange(m) - 0.4 + (k + 0.5) * width
            ax.bar(xs, hi - lo, bottom=lo, width=width, color=f"C{k}", alpha=0.6, label=f"{k + 1} log(s)")
        ax.plot(np.arange(m), b["truth"], "k_", ms=12, mew=2, label="truth")
        ax.set_xticks(np.arange(m))
        ax.set_xticklabels([lab.split(" (")[0] for lab in b["labels"]], rotation=90, fontsize=7)
        ax.set_ylim(-1.05, 1.05)
        ax.set_ylabel("x (prior: [-1, 1])")
        ax.set_title(f"{arm}: the box found from the logs, per direction")
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=7, ncol=counts + 1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)

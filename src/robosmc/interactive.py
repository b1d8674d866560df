"""Interactive figures for ``report.html``: time series, the arm in 3D, sweep curves (Plotly).

Everything here draws what the runs recorded (no simulation); the only
computation is the arm's forward kinematics (Pinocchio) at the displayed
instants. Long time series are thinned for display only (:func:`decimate`
keeps each bucket's extremes, so chattering stays visible); the saved data
are never touched.

:func:`run_figure` puts the 3D arm (desired motion as a ghost, each run's
actual motion solid, the payload's frame marked) beside the time-series
panels (error with its certificate band, ``s`` with ``±Φ``, ``k``, torque
with its limits) on one shared time axis. Its play button and time slider
are Plotly animation frames that move the arm and a cursor line on every
panel together, so no JavaScript of ours is needed. :func:`html_document`
assembles sections into one self-contained page with plotly.js inline.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import plotly.graph_objects as go
import plotly.io as pio
from plotly.colors import qualitative
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

from .simulation import SimulationResult

#: at most this many points of one time series are drawn (each bucket's min and max), and at least MIN_POINTS:
#: within that, POINT_BUDGET points over a figure's lines (about 11 bytes a point in the page)
MAX_POINTS = 1000
MIN_POINTS = 200
POINT_BUDGET = 200_000
#: instants of the 3D animation (and of the time slider)
FRAMES = 100
#: runs drawn at first; the others are one legend click away
SHOWN_RUNS = 4
COLORS = qualitative.Plotly
#: a joint's torque limit is drawn where some run's torque reaches this fraction of it
LIMIT_SHOWN = 0.25


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` thinned to at most ``max_points`` samples, keeping each bucket's smallest and largest value.

    A plain stride would alias a chattering signal into a smooth one; the
    envelope keeps its extent. Non-finite samples are kept as gaps.

    Examples
    --------
    >>> t = np.arange(10000) * 1e-3
    >>> y = np.sign(np.sin(2 * np.pi * 400 * t))  # chattering at 400 Hz
    >>> ts, ys = decimate(t, y, 200)
    >>> len(ts) <= 200, float(ys.min()), float(ys.max())
    (True, -1.0, 1.0)
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size <= max_points:
        return t, y
    buckets = max(max_points // 2, 1)
    edges = np.linspace(0, t.size, buckets + 1).astype(int)
    starts = edges[:-1][np.diff(edges) > 0]
    bucket = np.repeat(np.arange(starts.size), np.diff(np.append(starts, t.size)))
    valid = ~np.isnan(y)
    lo = _first_in_bucket(valid & (y == np.fmin.reduceat(np.where(valid, y, np.inf), starts)[bucket]), bucket,
                          starts)
    hi = _first_in_bucket(valid & (y == np.fmax.reduceat(np.where(valid, y, -np.inf), starts)[bucket]), bucket,
                          starts)
    gap = ~np.logical_or.reduceat(np.isfinite(y), starts)  # no finite sample: the bucket's first one only
    lo[gap] = hi[gap] = starts[gap]
    idx = np.unique(np.concatenate([lo, hi]))
    return t[idx], y[idx]


def _first_in_bucket(mask: np.ndarray, bucket: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per bucket, the first sample where ``mask`` holds (the bucket's first sample where it never does)."""
    where = np.flatnonzero(mask)
    b, first = np.unique(bucket[where], return_index=True)
    out = starts.copy()
    out[b] = where[first]
    return out


def _display(t: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`decimate`, in single precision (for the page only: 7 digits are plenty to look at)."""
    ts, ys = decimate(t, y, max_points)
    return ts.astype(np.float32), ys.astype(np.float32)


@dataclass(frozen=True)
class DisplayRun:
    """One run to draw: its label, result, and what the 3D view needs.

    Attributes
    ----------
    label : str
        Legend name.
    result : SimulationResult
        The saved result.
    kinematics : pinocchio.Model or None
        The robot's model (only its kinematics are used); ``None``: no 3D view of this run.
    tip_frame : str or None
        The frame carrying the payload.
    payload : float or None
        The payload's mass (kg), marked at the tip frame.
    controller : str or None
        The controller's kind: the runs drawn at first cover every kind.
    """

    label: str
    result: SimulationResult
    kinematics: pin.Model | None = None
    tip_frame: str | None = None
    payload: float | None = None
    controller: str | None = None


def _shown(runs: list[DisplayRun]) -> list:
    """Which runs are drawn at first (``True``) or one legend click away (``"legendonly"``): the first run of
    each controller kind, then the next ones in order, :data:`SHOWN_RUNS` in all."""
    first = list({r.controller or r.label: k for k, r in reversed(list(enumerate(runs)))}.values())
    chosen = sorted(first)[:SHOWN_RUNS]
    chosen += [k for k in range(len(runs)) if k not in chosen][:max(SHOWN_RUNS - len(chosen), 0)]
    return [True if k in chosen else "legendonly" for k in range(len(runs))]


def skeleton(model: pin.Model, data: pin.Data, q: np.ndarray, tip_frame: str | None) -> tuple[np.ndarray,
                                                                                              np.ndarray]:
    """The arm drawn as capsules between joint frames: the polyline through the joint origins (NaN rows
    separate branches), and the tip frame's position.

    Parameters
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        The robot (its kinematics) and a workspace.
    q : (nq,) array
        The configuration.
    tip_frame : str or None
        Frame drawn at the end of its joint's link; ``None``: the last joint's origin.
    """
    pin.forwardKinematics(model, data, q)
    pts, last = [data.oMi[0].translation.copy()], 0
    for j in range(1, model.njoints):
        parent = model.parents[j]
        if parent != last:
            pts += [np.full(3, np.nan), data.oMi[parent].translation.copy()]
        pts.append(data.oMi[j].translation.copy())
        last = j
    tip = data.oMi[model.njoints - 1].translation.copy()
    if tip_frame is not None and model.existFrame(tip_frame):
        fid = model.getFrameId(tip_frame)
        pin.updateFramePlacements(model, data)
        parent = model.frames[fid].parentJoint
        if parent != last:
            pts += [np.full(3, np.nan), data.oMi[parent].translation.copy()]
        tip = data.oMf[fid].translation.copy()
        pts.append(tip)
    return np.array(pts), tip


@dataclass(frozen=True)
class _Panel:
    key: str
    title: str

    def series(self, res: SimulationResult, j: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The panel's line and its band (a symmetric bound, or None) for joint ``j``."""
        sig = res.signals
        if self.key == "e":
            return _column(res.e, j), _column(sig.get("precision_bound"), j)
        if self.key == "s":
            return _column(sig.get("s"), j), _column(sig.get("Phi"), j)
        if self.key == "k":
            return _column(sig.get("k"), j), None
        return _column(res.tau, j), None


PANELS = (_Panel("e", "tracking error e (rad); dashed: certificate"), _Panel("s",
                                                                             "sliding variable s; dashed: ±Φ"),
          _Panel("k", "gain k (N·m)"), _Panel("tau", f"commanded torque τ (N·m); dotted: limits (where "
                                                     f"reached to {LIMIT_SHOWN:.0%})"))


def _column(a, j: int) -> np.ndarray | None:
    if a is None:
        return None
    a = np.asarray(a)
    return a[:, j] if a.ndim == 2 and j < a.shape[1] else None


def _torque_limits(res: SimulationResult) -> list | None:
    return (res.meta.get("plant") or {}).get("torque_limits")


def _hover(name: str, unit: str) -> str:
    return f"{html.escape(name)}<br>t = %{{x:.4f}} s<br>%{{y:.5g}} {unit}<extra></extra>"


def _add_series(fig, runs, panels, n: int, shown) -> list:
    """The time-series traces; returns, per trace, ``(joint, run index or None)`` for the joint menu."""
    tags = []
    lines = sum((line is not None) + 2 * (band is not None) for p in panels for r in runs for j in range(n)
                for line, band in (p.series(r.result, j),))
    max_points = int(np.clip(POINT_BUDGET // max(lines, 1), MIN_POINTS, MAX_POINTS))
    for row, panel in enumerate(panels, start=1):
        unit = "rad" if panel.key == "e" else ("N·m" if panel.key in ("k", "tau") else "")
        for r, run in enumerate(runs):
            color, res = COLORS[r % len(COLORS)], run.result
            for j in range(n):
                line, band = panel.series(res, j)
                if line is None:
                    continue
                ts, ys = _display(res.t, line, max_points)
                fig.add_trace(go.Scatter(x=ts, y=ys, mode="lines", name=run.label, legendgroup=f"run{r}",
                                         showlegend=row == 1, line=dict(color=color, width=1.5),
                                         hovertemplate=_hover(f"{run.label} · joint {j + 1}",
                                                              unit)), row=row, col=2)
                tags.append((j, r))
                if band is not None:
                    tb, yb = _display(res.t, band, max_points)
                    for sign in (1, -1):
                        fig.add_trace(go.Scatter(x=tb, y=sign * yb, mode="lines", legendgroup=f"run{r}",
                                                 showlegend=False, line=dict(color=color, width=1, dash="dash"),
                                                 hovertemplate=_hover(f"{run.label} · bound, joint {j + 1}",
                                                                      unit)),
                                      row=row, col=2)
                        tags.append((j, r))
        if panel.key == "tau":
            _add_limits(fig, runs, n, row, tags)
    return tags


def _add_limits(fig, runs, n: int, row: int, tags: list) -> None:
    """The actuators' torque limits (dotted), once per joint, from the first run that states them."""
    limits = next((lim for lim in (_torque_limits(r.result) for r in runs) if lim), None)
    if not limits:
        return
    t0, t1 = min(r.result.t[0] for r in runs), max(r.result.t[-1] for r in runs)
    for j in range(min(n, len(limits))):
        peak = max(float(np.nanmax(np.abs(r.result.tau[:, j]),
                                   initial=0.0)) for r in runs if j < r.result.tau.shape[1])
        if limits[j] is None or peak < LIMIT_SHOWN * limits[j]:  # far off scale: it would flatten the torques
            continue
        for sign in (1, -1):
            fig.add_trace(go.Scatter(x=[t0, t1], y=[sign * limits[j]] * 2, mode="lines", showlegend=False,
                                     line=dict(color="black", width=1, dash="dot"),
                                     hovertemplate=_hover(f"torque limit, joint {j + 1}", "N·m")), row=row, col=2)
            tags.append((j, None))


def _arm_frames(runs, times) -> tuple[list, np.ndarray]:
    """Per displayed instant, the traces of the arm: the desired ghost (first run) and each run's actual arm
    and tip; and the bounding box of all of them."""
    data = {id(r.kinematics): r.kinematics.createData() for r in runs}
    frames, boxes = [], []
    for tf in times:
        traces = []
        for r, run in enumerate(runs):
            res, m = run.result, run.kinematics
            k = min(int(np.searchsorted(res.t, tf)), res.t.size - 1)
            for which in (("desired", "actual") if r == 0 else ("actual",)):
                q = (res.q_d if which == "desired" else res.q)[k]
                pts, tip = skeleton(m, data[id(m)], q, run.tip_frame)
                traces.append((r, which, pts, tip))
                boxes.append(pts[np.isfinite(pts).all(axis=1)])
        frames.append(traces)
    return frames, np.vstack(boxes)


def _arm_traces(entry, runs, shown) -> list:
    """The Scatter3d traces (links and tip marker) of one instant."""
    out = []
    for r, which, pts, tip in entry:
        ghost = which == "desired"
        run = runs[r]
        color = "rgba(120,120,120,0.45)" if ghost else COLORS[r % len(COLORS)]
        name = "desired (ghost)" if ghost else run.label
        group = "desired" if ghost else f"run{r}"
        visible = True if ghost else shown[r]
        out.append(go.Scatter3d(x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode="lines+markers", name=name,
                                legendgroup=group, showlegend=ghost, visible=visible,
                                line=dict(color=color, width=12 if ghost else 8),
                                marker=dict(size=3, color=color), hovertemplate=f"{html.escape(name)}<br>"
                                "x %{x:.3f} m, y %{y:.3f} m, z %{z:.3f} m<extra></extra>"))
        what = f"payload {run.payload:g} kg" if run.payload else "tip frame"
        out.append(go.Scatter3d(x=[tip[0]], y=[tip[1]], z=[tip[2]], mode="markers", legendgroup=group,
                                showlegend=False, visible=visible, name=f"{name}: {what}",
                                marker=dict(size=7 if run.payload else 4, symbol="diamond", color=color),
                                hovertemplate=f"{html.escape(name)}: {what} ({run.tip_frame or 'last joint'})"
                                "<extra></extra>"))
    return out


def _arm_positions(entry) -> list:
    """What a frame changes: the positions of :func:`_arm_traces`' traces only (styles stay)."""
    out = []
    for _, _, pts, tip in entry:
        pts = pts.astype(np.float32)
        out += [dict(type="scatter3d", x=pts[:, 0], y=pts[:, 1], z=pts[:, 2]),
                dict(type="scatter3d", x=[float(tip[0])], y=[float(tip[1])], z=[float(tip[2])])]
    return out


def _scene_box(box: np.ndarray) -> dict:
    centre, half = (box.max(axis=0) + box.min(axis=0)) / 2, max(float(np.ptp(box, axis=0).max()) / 2, 0.05) * 1.1
    axes = {f"{a}axis": dict(range=[centre[i] - half, centre[i] + half], title=f"{a} (m)") for i, a in
            enumerate("xyz")}
    return dict(**axes, aspectmode="cube", camera=dict(eye=dict(x=1.6, y=-1.4, z=0.9)))


def _cursor(refs, t: float) -> list:
    return [dict(type="line", xref=x, yref=f"{y} domain", x0=t, x1=t, y0=0, y1=1, line=dict(color="black",
                 width=1.2, dash="dot")) for x, y in refs]


def _joint_menu(tags: list, n_traces: int, n: int, shown, arm_visible: list) -> dict:
    """A dropdown showing one joint at a time on every panel (the 3D view is unchanged)."""
    buttons = []
    for j in range(n):
        vis = [(shown[r] if r is not None else True) if jj == j else False for jj, r in tags]
        buttons.append(dict(label=f"joint {j + 1}", method="restyle", args=[{"visible": vis + arm_visible}]))
    return dict(buttons=buttons, direction="down", x=1.0, xanchor="right", y=1.0, yanchor="bottom",
                pad=dict(b=50), showactive=True, active=0)


def run_figure(runs: list[DisplayRun], *, title: str) -> dict:
    """The time series of ``runs`` on one time axis, with the arm in 3D where a run has kinematics, as a Plotly
    figure specification (``{"data", "layout", "frames"}``; :func:`figure_html` writes it).

    Panels (those some run recorded): tracking error with the certificate
    band, ``s`` with ``±Φ``, ``k``, the commanded torque with the actuators'
    limits; one colour per run, one joint at a time (the dropdown). The
    first :data:`SHOWN_RUNS` runs are drawn, the others are listed in the
    legend. With kinematics: play/pause and a time slider that move the arm
    and a cursor on every panel.

    Parameters
    ----------
    runs : list of DisplayRun
        The runs, all of one robot (or of one joint count).
    title : str
        Figure title.
    """
    n = max(r.result.q.shape[1] for r in runs)
    panels = [p for p in PANELS if any(p.series(r.result, 0)[0] is not None for r in runs)]
    arm = [r for r in runs if r.kinematics is not None]
    arm = arm if len(arm) == len(runs) else []
    specs = [[{"type": "scene", "rowspan": len(panels)} if arm and i == 0 else None, {"type": "xy"}]
             for i in range(len(panels))]
    fig = make_subplots(rows=len(panels), cols=2, specs=specs, column_widths=[0.42, 0.58] if arm else [0.001,
                                                                                                       0.999],
                        shared_xaxes=True, vertical_spacing=0.05, horizontal_spacing=0.05)
    shown = _shown(runs)
    tags = _add_series(fig, runs, panels, n, shown)
    for k, trace in enumerate(fig.data):  # joint 1 first
        trace.visible = (shown[tags[k][1]] if tags[k][1] is not None else True) if tags[k][0] == 0 else False
    refs = [(fig.get_subplot(row, 2).xaxis.plotly_name.replace("axis", ""),
             fig.get_subplot(row, 2).yaxis.plotly_name.replace("axis", "")) for row in range(1, len(panels) + 1)]
    for row, panel in enumerate(panels, start=1):
        fig.update_yaxes(title_text=panel.title.split(";")[0], row=row, col=2)
        fig.add_annotation(text=panel.title, xref=f"{refs[row - 1][0]} domain", yref=f"{refs[row - 1][1]} domain",
                           x=0, y=1.0, xanchor="left", yanchor="bottom", showarrow=False, font=dict(size=11))
    fig.update_xaxes(title_text="time (s)", row=len(panels), col=2)
    legend_rows = -(-(len(runs) + 1) // 3)  # three entries a row, below the figure
    bottom = 90 + 24 * legend_rows
    fig.update_layout(title=dict(text=title, y=0.995, yanchor="top"), height=max(250 * len(panels),
                                                                                 620) + 170 + bottom,
                      hovermode="closest", template="plotly_white",
                      legend=dict(orientation="h", x=0, y=-60 / (250 * len(panels)), yanchor="top",
                                  entrywidth=0.33, entrywidthmode="fraction"),
                      margin=dict(l=40, r=20, t=170, b=bottom))
    arm_visible, frames = [], []
    if arm:
        arm_visible, frames = _add_arm(fig, runs, shown, refs)
    fig.update_layout(updatemenus=list(fig.layout.updatemenus) + [_joint_menu(tags, len(fig.data), n, shown,
                                                                              arm_visible)])
    spec = fig.to_dict()
    spec["frames"] = frames
    return spec


def _add_arm(fig, runs, shown, refs) -> tuple[list, list]:
    """The 3D arm, the play/pause buttons and the slider; returns the visibility of its traces (for the joint
    menu) and its animation frames (arm and cursors, as plain dicts)."""
    t_end = max(float(r.result.t[-1]) for r in runs)
    times = np.linspace(float(runs[0].result.t[0]), t_end, FRAMES)
    per_time, box = _arm_frames(runs, times)
    first = len(fig.data)
    for trace in _arm_traces(per_time[0], runs, shown):
        fig.add_trace(trace, row=1, col=1)
    idx = list(range(first, len(fig.data)))
    # plain dicts, never plotly objects: building and checking a hundred frames was the slowest part of a report
    frames = [dict(name=f"{k}", data=_arm_positions(entry), traces=idx, layout=dict(shapes=_cursor(refs,
                                                                                                   float(tf))))
              for k, (tf, entry) in enumerate(zip(times, per_time))]
    top = 0.4 if len(refs) >= 3 else 0.0  # beside tall panels, the square view sits at the top
    fig.update_layout(scene=dict(**_scene_box(box), domain=dict(x=[0.0, 0.4], y=[top, 1.0])),
                      shapes=_cursor(refs, float(times[0])))
    step = dict(mode="immediate", frame=dict(duration=0, redraw=True), transition=dict(duration=0))
    fig.update_layout(
        updatemenus=[dict(type="buttons", direction="left", x=0.0, y=1.0, xanchor="left", yanchor="bottom",
                          pad=dict(b=50),
                          buttons=[dict(label="▶ play", method="animate",
                                        args=[None, dict(mode="immediate", fromcurrent=True, transition=dict(
                                            duration=0), frame=dict(duration=60, redraw=True))]),
                                   dict(label="❚❚ pause", method="animate", args=[[None], step])])],
        sliders=[dict(active=0, x=0.14, len=0.28, y=1.0, yanchor="bottom", currentvalue=dict(prefix="t = ",
                      suffix=" s"), pad=dict(t=0, b=10),
                      steps=[dict(label=f"{tf:.3g}", method="animate", args=[[f"{k}"], step])
                             for k, tf in enumerate(times)])])
    return [trace.visible for trace in fig.data[first:]], frames


def sweep_figure(points: list[dict], *, x_label: str, title: str, marks: list[dict] | None = None) -> go.Figure:
    """Fig.-5-style curves: max |e| against a sweep axis, every draw a point (hover: its run and parameters),
    the mean over draws per group as a line; diverged runs as crosses at the top.

    Parameters
    ----------
    points : list of dict
        ``{"group", "x", "y" (None if diverged), "text"}`` per run.
    x_label : str
        The axis' name and unit.
    title : str
        Figure title.
    marks : list of dict or None
        Vertical lines ``{"x", "text"}`` (e.g. a crossing point α).
    """
    fig = go.Figure()
    finite = [p["y"] for p in points if p["y"] is not None and np.isfinite(p["y"]) and p["y"] > 0]
    top = max(finite) * 3 if finite else 1.0
    groups = list(dict.fromkeys(p["group"] for p in points))
    for g, group in enumerate(groups):
        color = COLORS[g % len(COLORS)]
        pts = [p for p in points if p["group"] == group]
        ok = [p for p in pts if p["y"] is not None]
        xs = sorted({p["x"] for p in ok})
        mean = [float(np.mean([p["y"] for p in ok if p["x"] == x])) for x in xs]
        fig.add_trace(go.Scatter(x=xs, y=mean, mode="lines", name=f"{group} (mean)", legendgroup=group,
                                 line=dict(color=color), hovertemplate=f"{html.escape(group)}: mean "
                                                                       f"%{{y:.4g}} rad "
                                 f"at %{{x:.4g}}<extra></extra>"))
        fig.add_trace(go.Scatter(x=[p["x"] for p in ok], y=[p["y"] for p in ok], mode="markers", name=group,
                                 legendgroup=group, showlegend=False, marker=dict(color=color, size=6,
                                                                                  opacity=0.7),
                                 hovertext=[p["text"] for p in ok], hovertemplate="%{hovertext}<extra></extra>"))
        bad = [p for p in pts if p["y"] is None]
        if bad:
            fig.add_trace(go.Scatter(x=[p["x"] for p in bad], y=[top] * len(bad), mode="markers",
                                     name=f"{group}: diverged", legendgroup=group,
                                     marker=dict(color=color, symbol="x", size=9),
                                     hovertext=[p["text"] for p in bad],
                                     hovertemplate="%{hovertext}<extra></extra>"))
    for k, m in enumerate(marks or []):  # labels one above the other, so that close marks stay readable
        fig.add_vline(x=m["x"], line=dict(dash="dot", color="gray"))
        fig.add_annotation(x=m["x"], y=1.0 + 0.06 * k, xref="x", yref="paper", yanchor="bottom", showarrow=False,
                           text=f"{html.escape(m['text'])} = {m['x']:.3g}", font=dict(size=10, color="gray"))
    fig.update_layout(title=title, template="plotly_white", height=520 + 24 * len(marks or []),
                      hovermode="closest", xaxis_title=x_label, yaxis=dict(type="log", title="max |e| (rad)"),
                      margin=dict(t=80 + 24 * len(marks or [])))
    return fig


def certificate_figure(points: list[dict], *, title: str) -> go.Figure:
    """Each run's largest error after settling against its certificate, per joint (log-log): a point below
    the diagonal is within its certificate.

    Parameters
    ----------
    points : list of dict
        ``{"group", "bound", "error", "text"}`` per run and joint.
    title : str
        Figure title.
    """
    fig = go.Figure()
    for g, group in enumerate(dict.fromkeys(p["group"] for p in points)):
        sel = [p for p in points if p["group"] == group]
        fig.add_trace(go.Scatter(x=[p["bound"] for p in sel], y=[p["error"] for p in sel], mode="markers",
                                 name=group, marker=dict(color=COLORS[g % len(COLORS)], size=7, opacity=0.75),
                                 hovertext=[p["text"] for p in sel], hovertemplate="%{hovertext}<extra></extra>"))
    vals = [v for p in points for v in (p["bound"], p["error"]) if v and v > 0]
    if vals:
        lo, hi = min(vals) / 2, max(vals) * 2
        fig.add_trace(go.Scatter(x=[lo, hi], y=[lo, hi], mode="lines", name="error = certificate",
                                 line=dict(color="black", dash="dash"), hoverinfo="skip"))
    fig.update_layout(title=title, template="plotly_white", height=480, hovermode="closest",
                      xaxis=dict(type="log", title="certificate (rad)"),
                      yaxis=dict(type="log", title="max |e| after settling (rad)"))
    return fig


#: a ring of the tube is drawn every this many seconds of the run, each of RING_POINTS points
RING_EVERY, RING_POINTS = 0.05, 24


def _rings(desired: np.ndarray, radius: np.ndarray, every: int) -> np.ndarray:
    """Circles of the tube's radius about the desired tool path, across its direction, every ``every`` ticks
    (NaN-separated, for one 3D line trace); none where no radius is guaranteed."""
    pts = []
    theta = np.linspace(0.0, 2 * np.pi, RING_POINTS)
    u_prev = np.array([0.0, 0.0, 1.0])
    for k in range(0, desired.shape[0], every):
        r = radius[k]
        if not np.isfinite(r):
            continue
        step = desired[min(k + every, desired.shape[0] - 1)] - desired[max(k - every, 0)]
        axis = step / np.linalg.norm(step) if np.linalg.norm(step) > 1e-9 else u_prev  # at rest: the last axis
        u_prev = axis
        a = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(axis, a)
        pts += [desired[k] + r * (np.cos(t) * a + np.sin(t) * b) for t in theta] + [np.full(3, np.nan)]
    return np.array(pts) if pts else np.zeros((0, 3))


def tube_figure(runs: list[DisplayRun], *, title: str) -> go.Figure:
    """The tool's desired path with its guaranteed tube (rings) and the measured path, in 3D, and the tube's
    radius against time beside the measured tool error (mm), for the runs that recorded a tube
    (:meth:`~robosmc.simulation.tool_tube.ToolTube.signals`).

    Parameters
    ----------
    runs : list of DisplayRun
        Runs with ``tool_desired``, ``tool_measured``, ``tool_tube_radius`` and ``tool_error`` signals.
    title : str
        Figure title.
    """
    fig = make_subplots(rows=1, cols=2, column_widths=[0.55, 0.45], specs=[[{"type": "scene"}, {"type": "xy"}]],
                        subplot_titles=("the tool's path (m): desired, measured, the tube", "tube radius and "
                                                                                           "tool error (mm)"))
    for i, run in enumerate(runs):
        sig, c = run.result.signals, COLORS[i % len(COLORS)]
        t = run.result.t
        every = max(1, int(round(RING_EVERY / max(run.result.period, 1e-9))))
        d, m = np.asarray(sig["tool_desired"]), np.asarray(sig["tool_measured"])
        r, e = np.asarray(sig["tool_tube_radius"])[:, 0], np.asarray(sig["tool_error"])[:, 0]
        ring = _rings(d, r, every)
        group = dict(legendgroup=run.label)
        if i == 0:
            fig.add_trace(go.Scatter3d(x=d[:, 0], y=d[:, 1], z=d[:, 2], mode="lines", name="desired path",
                                       line=dict(color="grey", width=3)), row=1, col=1)
        fig.add_trace(go.Scatter3d(x=ring[:, 0], y=ring[:, 1], z=ring[:, 2], mode="lines",
                                   name=f"{run.label}: tube", line=dict(color=c, width=1), opacity=0.5,
                                   **group), row=1, col=1)
        fig.add_trace(go.Scatter3d(x=m[:, 0], y=m[:, 1], z=m[:, 2], mode="lines", name=f"{run.label}: measured",
                                   line=dict(color=c, width=4), **group), row=1, col=1)
        ts, rs = _display(t, 1e3 * np.nan_to_num(r, nan=np.nan), MAX_POINTS)
        fig.add_trace(go.Scatter(x=ts, y=rs, mode="lines", name=f"{run.label}: tube radius",
                                 line=dict(color=c, dash="dash"), **group), row=1, col=2)
        ts, es = _display(t, 1e3 * e, MAX_POINTS)
        fig.add_trace(go.Scatter(x=ts, y=es, mode="lines", name=f"{run.label}: tool error", line=dict(color=c),
                                 **group), row=1, col=2)
    fig.update_layout(title=title, template="plotly_white", height=560, scene=dict(aspectmode="data"))
    fig.update_yaxes(type="log", title_text="mm", row=1, col=2)
    fig.update_xaxes(title_text="t (s)", row=1, col=2)
    return fig


_STYLE = """body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1500px;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.2em;font-size:13px}td,th{border:1px solid #ccc;padding:3px 7px;
text-align:left;vertical-align:top}th{background:#f3f3f3}.no{color:#b00;font-weight:bold}.yes{color:#070}
.note{background:#fff6e0;border-left:4px solid #e0a000;padding:.4em .8em;margin:.6em 0}h2{margin-top:1.6em}
.figure{margin:1em 0 2em}"""


def html_document(title: str, body: list[str]) -> str:
    """A self-contained page: ``body`` (HTML fragments, figures from :func:`figure_html`) with plotly.js inline.

    Parameters
    ----------
    title : str
        The page's title.
    body : list of str
        HTML fragments, in order.
    """
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_STYLE}</style>"
            f"<script type=\"text/javascript\">{get_plotlyjs()}</script></head>\n<body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def figure_html(fig: go.Figure | dict, div_id: str) -> str:
    """One figure (a Plotly figure, or a specification as :func:`run_figure` gives) as a ``<div>`` for
    :func:`html_document` (plotly.js is in the page's head)."""
    return '<div class="figure">' + pio.to_html(fig, full_html=False, include_plotlyjs=False, div_id=div_id,
                                                 auto_play=False, validate=False,
                                                 config={"displaylogo": False, "responsive": True}) + "</div>"

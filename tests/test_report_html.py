"""``report.html``: the figures' pieces checked against independent computations, and the pages opened in a real
browser (Playwright driving a headless Chromium: tools/ensure_chromium.sh installs one, `make test` runs it)."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from robosmc.experiments.common import load_results, save_results
from robosmc.experiments.report import write_report
from robosmc.experiments.run import run_scenario
from robosmc.experiments.scenario import validate
from robosmc.interactive import decimate, skeleton
from robosmc.models import bundled_path, from_mjcf

from .helpers import assert_reports_render

ROOT = Path(__file__).resolve().parents[1]
#: the size the issue allows a mailed report (plotly.js alone is ~4.8 MB)
SIZE_LIMIT = 10_000_000


# ---------------------------------------------------------------- the pieces, without a browser

@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 5000), max_points=st.integers(4, 600), seed=st.integers(0, 2**31 - 1))
def test_decimation_keeps_every_bucket_extreme(n, max_points, seed):
    """At most ``max_points`` samples of the series (all of it when it is that short), in time order, and in each of
    ``max_points // 2`` equal stretches of it its smallest and largest value (break-check:
    an identity decimator exceeds the count, a stride one misses extremes)."""
    rng = np.random.default_rng(seed)
    t, y = np.arange(n) * 1e-3, rng.standard_normal(n).cumsum() * (rng.random(n) < 0.9)
    ts, ys = decimate(t, y, max_points)
    if n <= max_points:
        assert np.array_equal(ts, t) and np.array_equal(ys, y)
        return
    assert len(ts) <= max_points
    assert np.all(np.diff(ts) > 0)  # in time order, no sample twice
    assert np.array_equal(np.interp(ts, t, y), ys)  # the drawn points are samples of the series
    edges = np.linspace(0, n, max_points // 2 + 1).astype(int)  # equal stretches, as the report's buckets
    for a, b in zip(edges[:-1], edges[1:]):
        drawn = ys[(ts >= t[a]) & (ts <= t[b - 1])]
        assert drawn.max(initial=-np.inf) == y[a:b].max() and drawn.min(initial=np.inf) == y[a:b].min()

def test_decimation_keeps_a_diverged_stretch_as_a_gap():
    """NaN after a divergence: each all-NaN bucket gives one NaN sample (a gap in the line), and a bucket mixing
    numbers and NaN keeps its numbers' extremes (break-check: a NaN-blind min/max returns NaN there)."""
    t = np.arange(1000) * 1e-3
    y = np.sin(40 * t)
    y[503:] = np.nan
    ts, ys = decimate(t, y, 100)  # 50 buckets of 20 samples: bucket 25 (500-519) mixes, 26-49 are NaN
    gaps = ts[np.isnan(ys)]
    np.testing.assert_array_equal(gaps, t[520::20])
    mixed = ys[(ts >= t[500]) & (ts <= t[519]) & ~np.isnan(ys)]
    assert mixed.max() == np.nanmax(y[500:520]) and mixed.min() == np.nanmin(y[500:520])



def test_decimation_keeps_chattering_visible():
    t = np.arange(20000) * 1e-4
    y = np.where(np.sin(2 * np.pi * 900 * t) > 0, 1.0, -1.0) * (1 + t)  # a 900-Hz switching with a growing level
    ts, ys = decimate(t, y, 400)
    # each of the 200 buckets (0.01 s, 9 switching periods) still spans the whole switching amplitude: one point
    # at +(1 + t), one at -(1 + t) near the bucket's end
    top, bottom = ys[ys > 0], ys[ys < 0]
    assert len(top) == len(bottom) == 200
    ends = (np.arange(200) + 1) * 0.01
    assert np.all(np.abs(top - (1 + ends)) < 1.2e-3) and np.all(np.abs(bottom + (1 + ends)) < 1.2e-3)  # 1 period


@pytest.mark.parametrize("name", ["mujoco_planar2.xml", "mujoco_lkc3.xml", "mujoco_puma560_dd.xml"])
def test_arm_drawn_where_mujoco_puts_its_joints(name, rng):
    """The 3D view's joint positions (Pinocchio's forward kinematics) against MuJoCo's joint anchors of the same
    file, at random configurations: two independent kinematics implementations."""
    path = bundled_path("lkc3").with_name(name)
    arm = from_mjcf(path)
    mj = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(mj)
    data = arm.pin_model.createData()
    for _ in range(5):
        q = rng.uniform(-2, 2, arm.n)
        d.qpos[:] = q
        mujoco.mj_kinematics(mj, d)
        pts, tip = skeleton(arm.pin_model, data, q, None)
        joints = pts[1:][np.isfinite(pts[1:]).all(axis=1)]  # the polyline after the base: the joints in order
        assert joints.shape == (arm.n, 3)
        assert np.allclose(joints, d.xanchor[: arm.n], atol=1e-9), (name, q)  # float64 against float64


def test_tip_frame_drawn_at_its_frame(tmp_path):
    """The payload's frame (the Panda's hand, from example-robot-data's URDF) is the last point drawn, at its own
    placement; the serial arm is one polyline."""
    import pinocchio as pin

    from robosmc.models.third_party import example_robot

    arm, _ = example_robot("panda", tmp_path)

    data = arm.pin_model.createData()
    q = np.linspace(-0.5, 0.5, arm.n)
    pts, tip = skeleton(arm.pin_model, data, q, arm.tip_frame)
    pin.framesForwardKinematics(arm.pin_model, data, q)
    assert np.allclose(tip, data.oMf[arm.pin_model.getFrameId(arm.tip_frame)].translation)
    assert np.allclose(pts[-1], tip)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.isfinite(seg).all() and seg.max() < 0.5  # a serial arm: one polyline, no link longer than 0.5 m


def _short_run(arm, duration=0.05):
    from robosmc.controllers import PD
    from robosmc.simulation import Plant, simulate
    from robosmc.trajectories import Quintic

    q0 = np.clip(np.zeros(arm.n), arm.lower_limits, arm.upper_limits)
    traj = Quintic(tuple(q0), tuple(q0 + 0.2), 0.05)
    return simulate(Plant(arm), PD(arm, traj, bandwidth=20.0, period=1e-3), traj, duration=duration)


@pytest.mark.parametrize("name", ["planar2", "lkc3", "puma560", "puma560_dd", "panda (URDF)", "mujoco_lkc3 (MJCF)"])
def test_every_arm_gets_its_3d_view(name, tmp_path):
    """Every bundled model and a third-party URDF / MJCF arm: the figure has the 3D view, one animation frame per
    displayed instant, finite joint positions, and the last frame shows the arm where the run ended."""
    from robosmc.interactive import FRAMES, DisplayRun, run_figure
    from robosmc.models import load
    from robosmc.models.third_party import example_robot

    if name.startswith("panda"):
        arm = example_robot("panda", tmp_path)[0]
    elif name.startswith("mujoco_lkc3"):
        arm = from_mjcf(bundled_path("lkc3").with_name("mujoco_lkc3.xml"))
    else:
        arm = load(name)
    res = _short_run(arm)
    fig = run_figure([DisplayRun("pd", res, arm.pin_model, arm.tip_frame, 0.3, "pd")], title=name)
    arms = [t for t in fig["data"] if t["type"] == "scatter3d"]
    assert len(arms) == 4 and len(fig["frames"]) == FRAMES  # ghost and run, each links + tip
    last = fig["frames"][-1]["data"][2]  # the run's links at the last instant
    pts, _ = skeleton(arm.pin_model, arm.pin_model.createData(), res.q[-1], arm.tip_frame)
    finite = np.isfinite(pts).all(axis=1)
    assert np.allclose(np.c_[last["x"], last["y"], last["z"]][finite], pts[finite], atol=1e-6)  # float32 shown
    assert "payload 0.3 kg" in arms[3]["name"]


def test_saved_results_keep_labels_with_dots_and_pipes(tmp_path):
    from robosmc.models import load

    arm = load("lkc3")
    res = _short_run(arm)
    labels = ["suction | payload 0.3", "suction | payload 0.5", "a.b"]
    save_results(tmp_path, {k: res for k in labels}, arm)
    back = load_results(tmp_path)
    assert [r.label for r in back] == labels and {r.robot for r in back} == {"lkc3"}
    assert len(list((tmp_path / "results").glob("*.npz"))) == 3  # no two labels share a file
    assert np.array_equal(back[0].result.q, res.q)


@pytest.fixture(scope="module")
def scenario_out(tmp_path_factory) -> Path:
    """A scenario's run (three controllers on the LKC arm) with its saved results and report."""
    import tomllib

    out = tmp_path_factory.mktemp("scenario")
    sc = tomllib.loads((ROOT / "examples" / "lkc_computed_torque_vs_suction.toml").read_text())
    # with the tool's tube: the example's plant has 1% longer links, which voids a tube; here they are the model's
    plant = {**sc["plant"], "perturbation": {**sc["plant"]["perturbation"], "length": 1.0}}
    run_scenario(validate({**sc, "duration": 1.0, "tool": {"frame": "tool"}, "plant": plant}), out)
    return out


#: the flagship (make demo, ~45 s) is the long tier's (make test-long): the default suite's reports are a scenario's
FLAGSHIP = pytest.param("flagship", marks=pytest.mark.long)


@pytest.fixture(scope="module", params=["scenario", FLAGSHIP])
def report_out(request, scenario_out) -> Path:
    """A folder with a report: the scenario's, and (long tier) the flagship's."""
    return scenario_out if request.param == "scenario" else request.getfixturevalue("flagship")


def test_report_tables_have_a_cell_per_heading(scenario_out):
    assert_reports_render(scenario_out)


@pytest.mark.long  # the flagship: make test-long
def test_the_flagship_report_tables_have_a_cell_per_heading(flagship):
    for folder in (flagship, flagship / "lkc-fig3", flagship / "s85-fig5"):
        assert_reports_render(folder)
    # the run names' parts have their own columns: the flagship's "part | run | controller"
    page = (flagship / "report.html").read_text()
    assert "<th>part</th><th>run</th><th>controller</th>" in page


@pytest.mark.long  # the flagship: make test-long
def test_flagship_gathers_both_parts_claims_with_their_numbers(flagship):
    top = json.loads((flagship / "summary.json").read_text())
    for part in ("lkc-fig3", "s85-fig5"):
        s = json.loads((flagship / part / "summary.json").read_text())
        for k, v in s["claims"].items():
            assert top["claims"][f"{part}: {k}"] is v
            assert top["claim_details"][f"{part}: {k}"] == s["claim_details"][k]
    parts = {f"{part}: {k}" for part in ("lkc-fig3", "s85-fig5")
             for k in json.loads((flagship / part / "summary.json").read_text())["claims"]}
    assert set(top["claims"]) == parts and len(parts) > 2  # every part's claims, and nothing else


def test_report_states_undeclared_effects(scenario_out):
    page = (scenario_out / "report.html").read_text()
    assert "Undeclared effects" in page and "coulomb_friction j1-3" in page  # the scenario's computed torque


@pytest.mark.long  # the flagship: make test-long
def test_report_states_every_claim(flagship):
    summary = json.loads((flagship / "summary.json").read_text())
    top = (flagship / "report.html").read_text()
    for claim, holds in summary["claims"].items():
        assert re.search(re.escape(claim) + r"</td><td class='(yes|no)'>" + ("yes" if holds else "NO"), top), claim


def test_report_is_self_contained_and_within_size(report_out):
    page = report_out / "report.html"
    text = page.read_text()
    assert page.stat().st_size <= SIZE_LIMIT, page.stat().st_size
    # nothing fetched: no element or stylesheet points outside the file
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)\s*=\s*["']?(https?:)?//""", text, re.I)
    assert not re.search(r"@import\s+url\(\s*['\"]?https?:", text)


def test_report_without_results_says_so(scenario_out, tmp_path):
    shutil.copy(scenario_out / "summary.json", tmp_path / "summary.json")
    write_report(tmp_path)
    page = (tmp_path / "report.html").read_text()
    assert "No time series" in page and "runs-0" not in page


# ---------------------------------------------------------------- in a real browser

def _chromium() -> str | None:
    """Debian's (or a user's) Chromium, else None: Playwright's own build (``playwright install chromium``)."""
    return os.environ.get("ROBOSMC_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import Error, sync_playwright

    with sync_playwright() as p:
        try:
            b = p.chromium.launch(executable_path=_chromium(), args=["--no-sandbox", "--use-angle=swiftshader",
                                                                    "--enable-unsafe-swiftshader"])
        except Error as exc:
            pytest.fail(f"no Chromium to run the browser tests ({exc}); `bash tools/ensure_chromium.sh` installs "
                        "one (README: Tests)")
        yield b
        b.close()


class Page:
    """A report opened in the browser, with every console message, page error and request recorded."""

    def __init__(self, browser, path: Path):
        self.page = browser.new_page(viewport={"width": 1500, "height": 1100})
        # every wait's guard against a hang, not a measure of speed: on the shared 2-core machine, with the
        # hypervisor taking a third of it, the page's load (plotly inlined, software WebGL) passed Playwright's
        # default 30 s in CI (2026-12-25); it takes a few seconds on a quiet machine
        self.page.set_default_timeout(300_000)
        self.errors, self.requests = [], []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(path.as_uri())
        self.page.wait_for_function("document.querySelectorAll('.js-plotly-plot').length > 0 && "
                                    "[...document.querySelectorAll('.js-plotly-plot')].every(g => g._fullLayout)")

    def js(self, script: str, arg=None):
        return self.page.evaluate(script, arg)


@pytest.fixture(scope="module")
def flagship_page(browser, flagship):
    page = Page(browser, flagship / "report.html")
    yield page
    page.page.close()


@pytest.fixture(scope="module", params=["scenario", FLAGSHIP])
def report_page(request, browser):
    """The scenario's page, and (long tier) the flagship's."""
    return request.getfixturevalue(f"{request.param}_page")


@pytest.fixture(scope="module")
def scenario_page(browser, scenario_out):
    page = Page(browser, scenario_out / "report.html")
    yield page
    page.page.close()


def test_pages_load_with_no_error_and_no_network(report_page):
    assert report_page.errors == []
    assert [u for u in report_page.requests if not u.startswith("file://")] == []


PANELS_JS = """() => [...document.querySelectorAll('.js-plotly-plot')].map(g => ({
  id: g.id,
  xy: [...g.querySelectorAll('.cartesianlayer .subplot')].map(sp =>
        [...sp.querySelectorAll('.scatterlayer .trace')].filter(t => t.style.opacity !== '0')
          .map(t => [...t.querySelectorAll('path.js-line')].reduce((a, p) => a + (p.getAttribute('d') || '').length, 0)
                    + t.querySelectorAll('path.point').length)
          .reduce((a, b) => a + b, 0)),
  scenes: [...g.querySelectorAll('.gl-container canvas')].length}))"""


def test_every_panel_draws_data(report_page, request):
    plots = report_page.js(PANELS_JS)
    assert plots
    for plot in plots:
        assert plot["xy"] and all(v > 0 for v in plot["xy"]), plot  # every panel has drawn lines or points
    runs = [plot for plot in plots if "runs" in plot["id"]]
    assert runs and all(plot["scenes"] > 0 for plot in runs)  # the 3D view of each time-series figure
    if "flagship" in request.node.callspec.id:
        ids = [plot["id"] for plot in plots]
        assert any("sweep" in i for i in ids)  # the flagship: both parts


def test_the_tool_tube_is_drawn_in_3d_beside_its_radius(scenario_page):
    """The tube figure: a 3D scene, each certified run's rings (radius at most its largest stated) and measured
    path, and the radius and error against time; computed torque (no certificate) has a path and no rings."""
    traces = scenario_page.js("""() => { const g = [...document.querySelectorAll('.js-plotly-plot')]
        .find(x => x.id.endsWith('tube')); return g ? {scenes: g.querySelectorAll('.gl-container canvas').length,
        data: g._fullData.map(t => ({name: t.name,
            n: Array.from(t.x || []).filter(v => v !== null && !Number.isNaN(v)).length}))}
        : null; }""")
    assert traces is not None and traces["scenes"] > 0
    n = {t["name"]: t["n"] for t in traces["data"]}
    assert n["suction: tube"] > 0 and n["suction: measured"] > 0 and n["suction: tube radius"] > 0
    assert n["computed torque: tube"] == 0 and n["computed torque: measured"] > 0


def _box(p: Page, selector: str) -> dict:
    return p.page.locator(selector).first.bounding_box()


def _scene_pixels(p: Page, plot_id: str) -> np.ndarray:
    """The 3D view of a figure, as screen pixels (WebGL drawing read from the screen, as a user sees it)."""
    p.page.locator(f"#{plot_id}").scroll_into_view_if_needed()
    scene = p.js(f"""() => {{ const g = document.getElementById('{plot_id}'), s = g._fullLayout.scene._scene;
        const r = g.getBoundingClientRect(), d = g._fullLayout.scene.domain, L = g._fullLayout;
        return {{x: r.left + L._size.l + d.x[0] * L._size.w, y: r.top + L._size.t + (1 - d.y[1]) * L._size.h,
                 width: (d.x[1] - d.x[0]) * L._size.w, height: (d.y[1] - d.y[0]) * L._size.h}}; }}""")
    png = p.page.screenshot(clip=scene)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _arm_pixels(img: np.ndarray) -> int:
    """Pixels of a strongly coloured arm (grid lines and the ghost are grey: |r-g|, |g-b| small)."""
    return int((np.abs(img[..., 0] - img[..., 1]) + np.abs(img[..., 1] - img[..., 2]) > 120).sum())


def _first_plot(p: Page) -> str:
    return p.js("() => document.querySelector('.js-plotly-plot[id*=runs]').id")


def test_the_arm_is_drawn_and_moves_when_played(scenario_page):
    p = scenario_page
    plot = _first_plot(p)
    before_img = _scene_pixels(p, plot)
    assert _arm_pixels(before_img) > 200  # the arm (a coloured capsule chain) is on the screen
    before = p.js(f"() => Array.from(document.getElementById('{plot}')._fullData.find(t => t.type === 'scatter3d'"
                  " && t.legendgroup === 'run0' && t.mode === 'lines+markers').x)")
    p.page.locator(f"#{plot} .updatemenu-button").filter(has_text="play").click()
    # a few frames are enough to see it move (each is drawn in software here: 30 took ~20 s)
    p.page.wait_for_function(f"document.getElementById('{plot}').layout.sliders[0].active >= 5")
    p.page.locator(f"#{plot} .updatemenu-button").filter(has_text="pause").click()
    after = p.js(f"() => Array.from(document.getElementById('{plot}')._fullData.find(t => t.type === 'scatter3d'"
                 " && t.legendgroup === 'run0' && t.mode === 'lines+markers').x)")
    assert not np.allclose(before, after)  # the drawn arm's joints moved
    assert np.abs(_scene_pixels(p, plot) - before_img).sum(axis=2).astype(bool).sum() > 100  # and so did the picture


def test_slider_moves_the_cursor_on_every_panel(scenario_page):
    p = scenario_page
    plot = _first_plot(p)
    p.page.locator(f"#{plot}").scroll_into_view_if_needed()
    rail = _box(p, f"#{plot} .slider-rail-rect")
    p.page.mouse.click(rail["x"] + 0.75 * rail["width"], rail["y"] + rail["height"] / 2)
    p.page.wait_for_timeout(500)
    state = p.js(f"""() => {{ const g = document.getElementById('{plot}'), L = g._fullLayout;
        const k = g.layout.sliders[0].active, t = parseFloat(L.sliders[0].steps[k].label);
        return {{k: k, n: L.sliders[0].steps.length, t: t, cursors: L.shapes.map(s => s.x0),
                 panels: Object.keys(L).filter(a => /^xaxis\\d*$/.test(a)).length,
                 end: Math.max(...g._fullData.filter(d => d.type === 'scatter' && d.x).map(d => Math.max(...Array.from(d.x))))}}; }}""")
    assert abs(state["k"] / (state["n"] - 1) - 0.75) < 0.05, state  # the step under the click
    assert len(state["cursors"]) == state["panels"] >= 3
    assert all(abs(c - state["cursors"][0]) < 1e-12 for c in state["cursors"])  # one time on every panel
    assert abs(state["cursors"][0] - state["t"]) <= 0.01 * state["end"] and state["cursors"][0] > 0.5 * state["end"]


def _hover_at(p: Page, plot: str, trace: int, point: int) -> str:
    """Move the real mouse over one data point of a trace and return the hover label's text."""
    p.page.locator(f"#{plot}").scroll_into_view_if_needed()
    xy = p.js(f"""() => {{ const g = document.getElementById('{plot}'), L = g._fullLayout, d = g._fullData[{trace}];
        const xa = L[(d.xaxis || 'x').replace('x', 'xaxis')], ya = L[(d.yaxis || 'y').replace('y', 'yaxis')];
        const r = g.getBoundingClientRect();
        const x = d.x[{point}], y = d.y[{point}];
        const py = ya.type === 'log' ? ya.l2p(Math.log10(y)) : ya.l2p(y);
        return [r.left + xa._offset + xa.l2p(x), r.top + ya._offset + py]; }}""")
    p.page.mouse.move(xy[0] - 3, xy[1] - 3)
    p.page.mouse.move(*xy)
    p.page.wait_for_selector(f"#{plot} .hoverlayer .hovertext")
    return p.page.locator(f"#{plot} .hoverlayer .hovertext").first.text_content()


def test_hover_shows_the_value(scenario_page):
    p = scenario_page
    plot = _first_plot(p)
    trace = p.js(f"() => document.getElementById('{plot}')._fullData.findIndex(t => t.type === 'scatter' && "
                 "t.visible === true)")
    n = p.js(f"() => document.getElementById('{plot}')._fullData[{trace}].x.length")
    x, y = p.js(f"() => {{ const d = document.getElementById('{plot}')._fullData[{trace}]; return [d.x[{n // 2}], "
                f"d.y[{n // 2}]]; }}")
    text = _hover_at(p, plot, trace, n // 2)
    name, xs, ys = p.js(f"() => {{ const d = document.getElementById('{plot}')._fullData[{trace}]; "
                        "return [d.name, Array.from(d.x), Array.from(d.y)]; }")
    m = re.search(r"joint 1\s*t = ([0-9.]+) s\s*(-?[0-9.e+-]+) rad", text)
    assert m and text.startswith(name), text
    t_shown, value = float(m.group(1)), float(m.group(2))
    # the label is the hovered sample's own time and value (within a few pixels of the pointer: 1 s is ~800 px)
    k = int(np.argmin(np.abs(np.array(xs) - t_shown)))
    assert abs(xs[k] - t_shown) < 1e-4 and abs(t_shown - x) < 0.01, (text, x)
    assert value == pytest.approx(ys[k], rel=1e-4), (text, ys[k])  # %{y:.5g}: 5 digits


@pytest.mark.long  # the flagship: make test-long
def test_hover_on_a_sweep_point_names_its_run(flagship_page):
    q = flagship_page
    sweep = q.js("() => document.querySelector('.js-plotly-plot[id*=sweep]').id")
    marker = q.js(f"() => document.getElementById('{sweep}')._fullData.findIndex(t => t.mode === 'markers')")
    label = _hover_at(q, sweep, marker, 0)
    assert re.search(r"puma560(_dd)?-l\d+-r\d+-d\d+", label), label

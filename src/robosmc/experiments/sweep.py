"""Sweeps: a base scenario over axes and seeded draws, on a process pool or a Dask cluster.

A sweep file (TOML)::

    base = "scenario.toml"          # a scenario file, relative to the sweep file
    draws = 3                       # random draws per point
    seed = 0                        # draw k of every point uses seed + k
    [axes]                          # each key a path into the scenario
    "plant.random.inertia" = [0.0, 0.1, 0.2]
    "controllers[0].bandwidth" = [10.0, 20.0]

Every point of the Cartesian product of the axes is run ``draws`` times;
draw ``k`` sets the scenario's ``seed`` and, if the plant is drawn, its
``plant.random.seed`` to ``seed + k``, so a run depends only on its point
and draw, never on the order or the worker. Each finished run is written
at once as one Parquet file ``DIR/table/<run_id>.parquet`` (written to a
temporary name, then renamed, so a killed sweep leaves only complete
files); the directory is one Parquet dataset, one row per run and
controller. ``resume=True`` skips the runs already there.

A run that diverges is a row with ``diverged = true``; a run whose
controller cannot be built for that point (e.g. an uncertainty too large
to bound) is a row with ``failed = true`` and the message: neither stops
the sweep.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
import uuid
from contextlib import contextmanager
from functools import partial
from pathlib import Path

import pyarrow as pa
from threadpoolctl import threadpool_limits
import pyarrow.parquet as pq
from tqdm import tqdm

from .. import __version__
from ..errors import RobosmcError
from ..plots import plot_sweep
from . import registry
from .executor import dispatch
from .scenario import ScenarioError, controller_labels, load_scenario, validate
from .schema import COUNT, REQUIRED, STRING, ArrayOf, Check, Key, Num, Table, read_toml

_INDEX = re.compile(r"^(\w+)\[(\d+)\]$")
DESIGNS = "designs"  # DIR/designs: the suction designs shared by the sweep's plants (experiments.designs)


def set_path(tree: dict, path: str, value) -> None:
    """Set ``tree[...]`` at a dotted path with list indices, e.g. ``controllers[1].bandwidth``."""
    parts = path.split(".")
    node = tree
    for i, part in enumerate(parts):
        if not isinstance(node, dict):
            raise ScenarioError(f"axes.{path}: {'.'.join(parts[:i])} is a value, not a table")
        m = _INDEX.match(part)
        last = i == len(parts) - 1
        if m:
            key, idx = m.group(1), int(m.group(2))
            if key not in node or not isinstance(node[key], list) or idx >= len(node[key]):
                raise ScenarioError(f"axes.{path}: {key}[{idx}] does not exist in the base scenario")
            if last:
                node[key][idx] = value
            else:
                node = node[key][idx]
        else:
            if last:
                node[part] = value
            else:
                if node.get(part) is None:
                    node[part] = {}
                node = node[part]


class Axes(Check):
    """The ``[axes]`` table: each key a path into the scenario, each value a non-empty array."""

    def __call__(self, path, v):
        if not isinstance(v, dict):
            raise ScenarioError(f"{path}: must be a table of arrays, got {v!r}")
        for k, values in v.items():
            if not re.match(AXIS_PATH, k):
                raise ScenarioError(f"{path}.{k}: must be a path into the scenario, keys joined by '.' and list "
                                    f"items by index, e.g. controllers[0].bandwidth or plant.random.inertia")
            if not isinstance(values, list) or not values:
                raise ScenarioError(f"{path}.{k}: must be a non-empty array of values, got {values!r}")
        return v

    def schema(self):
        return {"type": "object", "propertyNames": {"pattern": AXIS_PATH},
                "additionalProperties": {"type": "array", "minItems": 1}}


#: an axis' key: a dotted path into the scenario, list items by index (``controllers[0].bandwidth``)
AXIS_PATH = r"^\w+(\[\d+\])?(\.\w+(\[\d+\])?)*$"
SWEEP = Table({"base": Key(STRING, REQUIRED, "a scenario file, relative to the sweep file"),
               "name": Key(STRING, None, "the sweep's name in summary.json (default: the file's stem)"),
               "draws": Key(Num(1, integer=True), 1, "random draws per point [count]"),
               "controllers": Key(ArrayOf(STRING), None,
                                  "run only these of the base scenario's controllers, by label (name, or kind and "
                                  "position): the others are neither built nor designed (default all)"),
               "seed": Key(COUNT, 0, "draw k of every point uses seed + k (the scenario's and its plant.random's) "
                                     "[count]"),
               "axes": Key(Axes(), {}, "each key a path into the base scenario (controllers[0].bandwidth), each "
                                       "value the array of its values; every point of their product is run")})


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of sweep files (``robosmc schema --sweep``): what :func:`load_sweep`
    accepts of the file itself (each point is then checked as a scenario).

    Examples
    --------
    >>> sorted(json_schema()["properties"])
    ['axes', 'base', 'controllers', 'draws', 'name', 'seed']
    """
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "robosmc sweep",
            **SWEEP.schema()}


#: the scenario keys a sweep sets itself for each draw (``seed + k``): never an axis
DRAW_SET = ("seed", "plant.random.seed")

#: The most runs (points x draws) one sweep file may ask for
MAX_RUNS = 1_000_000


def load_sweep(path: str | Path) -> dict:
    """Read a sweep file: the base scenario (validated), the axes and the draws."""
    p = Path(path)
    data = SWEEP("", read_toml(p, "sweep file"))
    runs = data["draws"] * math.prod(len(v) for v in data["axes"].values())
    if runs > MAX_RUNS:  # before anything is expanded (each run is a copy of the scenario)
        raise ScenarioError(f"draws: {data['draws']} draws x {runs // data['draws']} points = {runs} runs, "
                            f"above the "
                            f"{MAX_RUNS} a sweep file may ask for")
    for k in data["axes"]:
        if k in DRAW_SET:
            raise ScenarioError(f"axes.{k}: every run's {k} is the sweep's seed + the draw, so this axis would be "
                                f"overwritten: vary the sweep's seed or draws instead")
    base = load_scenario(p.parent / data["base"])
    labels = controller_labels(base)
    unknown = [x for x in data["controllers"] or () if x not in labels]
    if unknown or data["controllers"] == []:
        raise ScenarioError(f"controllers: {unknown or 'none'} not among the base scenario's {labels}")
    return {"name": data["name"] or p.stem, "base": base, "axes": data["axes"], "draws": data["draws"],
            "seed": data["seed"], "controllers": data["controllers"]}


#: the fingerprint's parts a resumed sweep must share; its axes' values and its draws may grow (or shrink)
SAME_SWEEP = ("base", "axis_names", "seed", "robosmc_version", "table_columns", "controllers")


def fingerprint(sweep: dict) -> dict:
    """What makes a sweep the same sweep (:data:`SAME_SWEEP`: base scenario, the axes' names, seed, robosmc
    version, the table's columns, the controllers run) and its hash, with the axes' values and draws recorded
    beside them: a table written with other columns is never resumed into."""
    parts = {"base": sweep["base"], "axis_names": list(sweep["axes"]), "seed": sweep["seed"],
             "robosmc_version": __version__, "table_columns": [f.name for f in SCHEMA],
             "controllers": sweep.get("controllers"),
             "axes": sweep["axes"], "draws": sweep["draws"]}
    text = json.dumps(parts, sort_keys=True, default=str)
    return {"sha256": hashlib.sha256(text.encode()).hexdigest(),
            "parts": {k: hashlib.sha256(json.dumps(v, sort_keys=True, default=str).encode()).hexdigest()[:16]
                      for k, v in parts.items()}}


def check_resume(out: Path, new: dict) -> None:
    """Refuse to continue a sweep in ``out`` that is not this one, saying which part differs."""
    old_file = out / "sweep.json"
    old = json.loads(old_file.read_text()).get("fingerprint") if old_file.is_file() else None
    if old is None:
        raise ScenarioError(f"{out} holds finished runs but no sweep fingerprint (sweep.json): it was written by "
                            f"another version or another program; use a new output folder")
    differ = [k for k in SAME_SWEEP if old["parts"].get(k) != new["parts"][k]]
    if differ:
        raise ScenarioError(f"{out} holds another sweep ({', '.join(differ)} differ from this sweep file's): "
                            f"resume only the same sweep (its axes may take more values, or fewer, and its draws "
                            f"may change), or use a new output folder")


def axis_labels(names: list[str]) -> dict[str, str]:
    """Each axis' shortest dotted tail no other axis shares (``plant.payload`` -> ``payload``; two
    ``controllers[i].bandwidth`` keep their whole paths), for run ids.

    Examples
    --------
    >>> axis_labels(["plant.payload", "controllers[0].bandwidth", "controllers[1].bandwidth"])["plant.payload"]
    'payload'
    """
    out = {}
    for name in names:
        parts = name.split(".")
        for k in range(1, len(parts) + 1):
            tail = ".".join(parts[-k:])
            if all(o == name or not ("." + o).endswith("." + tail) for o in names):
                break
        out[name] = tail
    return out


_PLAIN = re.compile(r"^[A-Za-z0-9.+\-]+$")
#: the longest readable part of a run id (a file name, with room for a temporary file's suffix)
MAX_ID = 150


def _cell_text(v) -> str | None:
    """An axis value as it reads in a run id (``0.1``, ``20``, ``true``, ``rk4``), or ``None`` when it has no
    plain spelling (a list, a string with other characters)."""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int, float)):
        short = f"{v:g}"
        return short if float(short) == v else repr(v)
    return v if isinstance(v, str) and _PLAIN.match(v) else None


def run_id(point: dict, d: int, labels: dict[str, str]) -> str:
    """``payload=0.02-bandwidth=20-d000``: each axis' label and value, and the draw; the same for a point
    whatever the other points, so an axis given more values adds runs and keeps the finished ones. Where a value
    has no plain spelling, or the id would be too long, a hash of the whole point follows, so an id never stands
    for two points."""
    texts = {k: _cell_text(v) for k, v in point.items()}
    readable = "-".join(f"{labels[k]}={t if t is not None else '~'}" for k, t in texts.items())
    readable = f"{readable}-d{d:03d}" if readable else f"d{d:03d}"
    if None in texts.values() or len(readable) > MAX_ID:
        key = json.dumps({"point": point, "draw": d}, sort_keys=True, default=str)
        readable = f"{readable[:MAX_ID]}-{hashlib.sha1(key.encode()).hexdigest()[:8]}"
    return readable


def preflight(specs: list[dict], budget=None) -> None:
    """Every point checked against its robot (per-joint lengths, work budget) before the first run; the budget's
    plant steps bound the whole sweep (every run's summed), its memory each run."""
    from .build import build_robot
    from .budget import Budget, check_budget
    from .scenario import check_joints

    budget = budget or Budget()
    joints: dict[str, int] = {}
    total = 0.0
    for s in specs:
        sc, key = s["scenario"], json.dumps(s["scenario"]["robot"], sort_keys=True)
        try:
            if key not in joints:
                joints[key] = build_robot(sc["robot"]).n
            check_joints(sc, joints[key])
            total += check_budget(sc, joints[key], budget).steps
        except RobosmcError as exc:
            raise ScenarioError(f"point {s['point']} (run {s['run_id']}): {exc}") from exc
    if total > budget.max_ticks:
        raise ScenarioError(f"work budget: the sweep's {len(specs)} runs ask for {total:.3g} plant steps in "
                            f"all, above "
                            f"the limit {budget.max_ticks:.3g} (raise it with --max-ticks, or fewer points "
                            f"or draws)")


def expand(sweep: dict) -> list[dict]:
    """Every run of a sweep: ``{"run_id", "point", "draw", "seed", "scenario", "only"}``, validated (``only``:
    the controllers to run, the sweep's ``controllers``, or ``None`` for all)."""
    names = list(sweep["axes"])
    labels = axis_labels(names)
    runs = []
    for values in itertools.product(*(sweep["axes"][k] for k in names)):
        point = dict(zip(names, values))
        for d in range(sweep["draws"]):
            sc = copy.deepcopy(sweep["base"])
            for k, v in point.items():
                set_path(sc, k, v)
            seed = sweep["seed"] + d
            sc["seed"] = seed
            if sc["plant"].get("random") is not None:
                sc["plant"]["random"]["seed"] = seed
            try:
                sc = validate(sc)
            except ScenarioError as exc:
                raise ScenarioError(f"point {point}: {exc}") from exc
            runs.append({"run_id": run_id(point, d, labels), "point": point, "draw": d, "seed": seed,
                         "scenario": sc, "only": sweep.get("controllers")})
    return runs


METRIC_COLUMNS = ("max_error", "rms_error", "max_error_after_settle", "rms_error_after_settle", "predicted_bound",
                  "final_bound", "max_torque", "chattering_per_joint")
#: the scalar Metrics fields beyond the ones every row had (each a column: a paper's table needs them all)
SCALAR_METRICS = (("effort", pa.float64()), ("saturated_ticks", pa.int64()), ("layer_violations", pa.int64()),
                  ("certified_share_end", pa.float64()), ("certificate_restarts", pa.int64()))


def run_one(spec: dict, designs=None) -> tuple[str, list[dict]]:
    """Run one point and draw; return its rows (never raises for a diverged or impossible run).

    ``designs``: a :class:`~robosmc.experiments.designs.DesignCache`, or the folder of one (a worker process
    opens it), where the suction designs of the sweep's other plants are shared."""
    from .designs import DesignCache
    from .run import simulate_scenario

    base = {"run_id": spec["run_id"], "point": json.dumps(spec["point"], sort_keys=True), "draw": spec["draw"],
            "seed": spec["seed"]}
    if designs is not None and not isinstance(designs, DesignCache):
        designs = DesignCache(designs)
    try:
        # one BLAS thread for the whole run (design, simulation, metrics): at these sizes a second thread only
        # spin-waits on the core another worker needs
        with threadpool_limits(limits=1, user_api="blas"):
            _, entries, refused = simulate_scenario(spec["scenario"], designs=designs, only=spec.get("only"))
    except RobosmcError as exc:
        return spec["run_id"], [{**base, "controller": "", "failed": True, "message": str(exc)}]
    except Exception as exc:  # noqa: BLE001 - a bug at one point is that point's failure, the sweep goes on
        return spec["run_id"], [{**base, "controller": "", "failed": True,
                                 "message": f"internal error: {type(exc).__name__}: {exc}"}]
    rows = [{**base, "controller": label, "failed": True, "message": f"refused: {r['message']}"}
            for label, r in refused.items()]
    for label, e in entries.items():
        row = {**base, "controller": label, "failed": False, "message": "",
               "diverged": bool(e["diverged"]), "diverged_at": e["diverged_at"],
               "bound_violations": int(e["bound_violations"]), "chattering": float(e["chattering"]),
               "certificate_void_from": e.get("certificate_void_from"),
               "violations_while_valid": int(e.get("violations_while_valid", 0)),
               "certified_share": e.get("certified_share"), "first_certified_at": e.get("first_certified_at"),
               "certificate_void_causes": json.dumps(e.get("certificate_void_causes", [])),
               "undeclared": json.dumps(e.get("undeclared", [])),
               "controller_params": json.dumps(e["params"].get("controller", {}), sort_keys=True, default=str)}
        for k in METRIC_COLUMNS:
            row[k] = e.get(k)
        for k, _ in SCALAR_METRICS:
            row[k] = e.get(k)
        rows.append(row)
    return spec["run_id"], rows


def row_entry(row: dict, *, robot: str | None, controller: str | None = None, law: str | None = None,
              params: dict | None = None, outside_declared_bounds: bool = False,
              extra: dict | None = None) -> dict:
    """One ``runs[*]`` entry of ``summary.json`` (docs/outputs.md) from a row of the sweep table.

    A failed row (the scenario could not be built or run) names no controller: it is
    ``"<run_id> (failed)"`` with ``failed = true`` and the message, and no metrics.
    """
    params = params if params is not None else {"point": json.loads(row["point"]), "draw": row["draw"],
                                                "seed": row["seed"]}
    if row["failed"]:
        label = f"{row['run_id']} | {row['controller']}" if row["controller"] else row["run_id"]
        return {"name": f"{label} (failed)", "robot": robot, "controller": None, "law": None,
                "failed": True, "message": row["message"], "params": params}
    return {"name": f"{row['run_id']} | {row['controller']}", "robot": robot,
            "controller": controller or row["controller"], "law": law, "params": params, "payload": None,
            "T_beta": None, "outside_declared_bounds": outside_declared_bounds, "expect_violation": False,
            **{k: row.get(k) for k in METRIC_COLUMNS}, **{k: row.get(k) for k, _ in SCALAR_METRICS},
            "bound_violations": row["bound_violations"],
            "chattering": row["chattering"], "diverged": row["diverged"], "diverged_at": row["diverged_at"],
            "certificate_void_from": row.get("certificate_void_from"),
            "violations_while_valid": row.get("violations_while_valid") or 0,
            "certified_share": row.get("certified_share"), "first_certified_at": row.get("first_certified_at"),
            "certificate_void_causes": json.loads(row["certificate_void_causes"])
            if row.get("certificate_void_causes") else [],
            "undeclared": json.loads(row["undeclared"]) if row.get("undeclared") else [], **(extra or {})}


SCHEMA = pa.schema([
    ("run_id", pa.string()), ("point", pa.string()), ("draw", pa.int64()), ("seed", pa.int64()),
    ("controller", pa.string()), ("failed", pa.bool_()), ("message", pa.string()),
    ("diverged", pa.bool_()), ("diverged_at", pa.float64()), ("bound_violations", pa.int64()),
    ("chattering", pa.float64()), ("undeclared", pa.string()),
    ("certificate_void_from", pa.float64()), ("violations_while_valid", pa.int64()),
    ("certified_share", pa.float64()), ("first_certified_at", pa.float64()),
    ("certificate_void_causes", pa.string()), ("controller_params", pa.string()),
    *SCALAR_METRICS,
    *[(k, pa.list_(pa.float64())) for k in METRIC_COLUMNS],
])


def _axis_type(values: list) -> pa.DataType:
    """An axis column's type: bool, float64 for numbers (whole ones too, so an axis given a fraction later is
    the same column), string; anything else (lists, mixed) JSON text."""
    if all(isinstance(v, bool) for v in values):
        return pa.bool_()
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return pa.float64()
    return pa.string() if all(isinstance(v, str) for v in values) else pa.large_string()


def table_schema(points: list[dict]) -> pa.Schema:
    """:data:`SCHEMA` and one column per axis, named by its path (``plant.payload``; ``point.<path>`` where a
    path is a column's name already), each run's value in it: the table is ready to filter and group.
    JSON-text columns are ``large_string``, so that their type says how to read them."""
    values: dict[str, list] = {}
    for point in points:
        for k, v in point.items():
            values.setdefault(k, []).append(v)
    taken = set(SCHEMA.names)
    fields = [pa.field(k if k not in taken else f"point.{k}", _axis_type(v), metadata={"axis": k})
              for k, v in values.items()]
    return pa.schema([*SCHEMA, *fields])


def _axis_cell(field: pa.Field, point: dict):
    """A run's cell of an axis column (the same for each of its rows)."""
    v = point.get(field.metadata[b"axis"].decode())
    if field.type == pa.float64() and v is not None:
        return float(v)  # a whole number beyond int64 (10**31) as the float it is; Arrow would not convert it
    return json.dumps(v) if field.type == pa.large_string() and v is not None else v


def write_rows(table_dir: Path, run_id: str, rows: list[dict], schema: pa.Schema = SCHEMA,
               point: dict | None = None) -> Path:
    """One run's rows as ``table_dir/<run_id>.parquet``, atomically (temporary file, then rename); ``schema``
    (:func:`table_schema`) adds the axis columns, ``point`` their values."""
    table_dir.mkdir(parents=True, exist_ok=True)
    cols = {f.name: [r.get(f.name) for r in rows] for f in SCHEMA}
    for f in schema:
        if f.name not in cols:
            cols[f.name] = [_axis_cell(f, point or {})] * len(rows)
    tmp = table_dir / f".{run_id}.{os.getpid()}.{uuid.uuid4().hex[:8]}.parquet.tmp"  # unique to this writer
    pq.write_table(pa.table(cols, schema=schema), tmp)
    final = table_dir / f"{run_id}.parquet"
    os.replace(tmp, final)
    return final


def done_ids(table_dir: Path) -> set[str]:
    """The run ids already in the table (one file each)."""
    return {p.stem for p in table_dir.glob("*.parquet")} if table_dir.is_dir() else set()


def read_table(out: str | Path) -> pa.Table:
    """The whole results table of a sweep directory: one row per run and controller, the axes as columns
    (:func:`table_schema`; a sweep resumed with more values of an axis has them all)."""
    table = Path(out) / "table"
    files = list(table.glob("*.parquet"))
    if not files:
        return SCHEMA.empty_table()
    # the newest file's columns, the latest sweep's; an older file's are cast to them (a number axis is float64 in
    # every file, so one given more values reads as one column)
    newest = max(files, key=lambda f: f.stat().st_mtime_ns)
    return pq.read_table(table, schema=pq.read_schema(newest))


def read_frame(out: str | Path):
    """:func:`read_table` as a pandas ``DataFrame`` (``pip install -e '.[analysis]'``): the axes' columns ready
    for ``groupby``, the per-joint metrics as arrays.

    Examples
    --------
    >>> import pandas  # doctest: +SKIP
    >>> read_frame("out/sweep").groupby("plant.payload")["controller"].count()  # doctest: +SKIP
    """
    try:
        import pandas  # noqa: F401
    except ImportError:
        raise RobosmcError("read_frame needs pandas: pip install -e '.[analysis]' (or pip install pandas), or use "
                           "read_table for the same table as pyarrow") from None
    return read_table(out).to_pandas()


def _run_and_write(spec: dict, designs, table_dir: Path, schema: pa.Schema = SCHEMA) -> str:
    """:func:`run_one` then :func:`write_rows` (in a local worker process, or this one); returns the run id."""
    run_id, rows = run_one(spec, designs)
    write_rows(table_dir, run_id, rows, schema, spec["point"])
    return run_id


@contextmanager
def sweep_lock(out: Path):
    """An exclusive lock on the output folder for one sweep's lifetime; a second writer is refused."""
    import fcntl

    f = open(out / ".sweep.lock", "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ScenarioError(f"{out} is in use by another sweep (its lock {out / '.sweep.lock'} is held): wait for "
                            f"it to finish, or use another output folder") from None
    try:
        yield
    finally:
        fcntl.flock(f, fcntl.LOCK_UN)
        f.close()


def execute(specs: list[dict], out: Path, *, workers: int = 1, scheduler: str | None = None,
            resume: bool = False, progress: bool = True) -> int:
    """Run the specs not yet in ``out/table`` (through :func:`~robosmc.experiments.executor.dispatch`); each
    finished run is written at once. Returns how many ran."""
    from .designs import DesignCache

    table_dir = Path(out) / "table"
    have = done_ids(table_dir)
    if have and not resume:
        raise ScenarioError(f"{out} already holds {len(have)} finished runs: use resume to continue the sweep")
    todo = [s for s in specs if s["run_id"] not in have]
    folder = str((Path(out) / DESIGNS).resolve())  # the designs every plant of the sweep shares
    schema = table_schema([s["point"] for s in specs])
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), disable=not progress, desc="runs", unit="run")
    if scheduler is not None:  # a cluster's workers need not share this disk: the rows are written here
        def written(spec, result):
            write_rows(table_dir, *result, schema, spec["point"])
            bar.update()

        kinds = {c["kind"] for s in todo for c in s["scenario"]["controllers"]}
        dispatch(partial(run_one, designs=folder), todo, done=written, scheduler=scheduler,
                 ship=registry.shipped(kinds))  # a controller of the user's own reaches the workers
    else:
        # each local worker writes its own runs' files (atomically; they share this disk): the parent, on the same
        # cores, only counts them; in this process one cache keeps the designs in memory too
        designs = DesignCache(folder) if workers <= 1 else folder
        dispatch(partial(_run_and_write, designs=designs, table_dir=table_dir, schema=schema), todo,
                 done=lambda spec, run_id: bar.update(), workers=workers)
    bar.close()
    return len(todo)


def summarize(out: Path, sweep_name: str, specs: list[dict], report: bool = True) -> Path:
    """``summary.json``, a figure per controller over the first axis, and (``report``) ``report.md`` from the
    table."""
    from .common import write_summary

    order = {s["run_id"]: i for i, s in enumerate(specs)}  # the sweep file's order: axes, then draws
    rows = [r for r in read_table(out).to_pylist() if r["run_id"] in order]
    rows.sort(key=lambda r: (order[r["run_id"]], r["controller"]))
    robot = specs[0]["scenario"]["robot"]["model"] if specs else None
    runs = [row_entry(r, robot=robot) for r in rows]
    plot_sweep(rows, out)
    return write_summary(out, sweep_name, runs, {}, fields=dict(run_name_parts=["run", "controller"],
                         runs_expected=len(specs),
                         runs_done=len({r["run_id"] for r in rows})), report=report)


def run_sweep(path: str | Path, out: str | Path, *, workers: int = 1, scheduler: str | None = None,
              resume: bool = False, progress: bool = True, budget=None, report: bool = True) -> Path:
    """``robosmc sweep``: expand, execute (resumable), summarise; return the summary path."""
    from .run import writable_folder

    sweep = load_sweep(path)
    specs = expand(sweep)
    preflight(specs, budget)
    out = writable_folder(out)
    fp = fingerprint(sweep)
    with sweep_lock(out):
        if done_ids(out / "table") and resume:
            check_resume(out, fp)
        (out / "sweep.json").write_text(json.dumps({"name": sweep["name"], "axes": sweep["axes"],
                                                    "draws": sweep["draws"], "seed": sweep["seed"],
                                                    "fingerprint": fp, "runs": [s["run_id"] for s in specs]},
                                                   indent=1, default=str))
        execute(specs, out, workers=workers, scheduler=scheduler, resume=resume, progress=progress)
        others = done_ids(out / "table") - {s["run_id"] for s in specs}
        if others:  # a resumed sweep whose file names fewer values than before: said, never silently dropped
            print(f"{out / 'table'} also holds {len(others)} runs of points this sweep file no longer names; they "
                  f"are kept there but left out of the summary")
        return summarize(out, sweep["name"], specs, report)

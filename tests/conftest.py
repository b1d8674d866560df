"""Shared fixtures and helpers for the robosmc tests."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def load_tool(name: str):
    """Import a script from ``tools/`` (not a package) by path."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up here
    spec.loader.exec_module(mod)
    return mod


def pytest_collection_modifyitems(config, items):
    """Under ``pytest -n`` (``--dist loadgroup``) each module runs on one worker, so that its module-scoped
    fixtures are made once; the modules that read the flagship's output share one worker and go first, so that
    the session's flagship (about 45 s) is made once, not once per worker, and early, not at the end."""
    def module(item):
        return item.nodeid.split("::", 1)[0]

    readers = {module(i) for i in items if "flagship" in getattr(i, "fixturenames", ())}
    for item in items:
        item.add_marker(pytest.mark.xdist_group("flagship" if module(item) in readers else module(item)))
    items.sort(key=lambda i: module(i) not in readers)  # stable: the order within each module is kept


@pytest.fixture(scope="session")
def flagship(tmp_path_factory) -> Path:
    """``make demo``'s output, made once per session: its parts (``lkc-fig3``, ``s85-fig5``) are what the
    reproductions' tests check, and its ``report.html`` is what the browser tests open."""
    from robosmc.experiments import flagship as job

    out = tmp_path_factory.mktemp("flagship")
    job.run(out)
    return out


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def random_state(model, rng: np.random.Generator, speed: float = 2.0):
    """A configuration inside the joint limits and a velocity and acceleration of size ~speed."""
    lo, hi = model.lower_limits, model.upper_limits
    q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
    return q, rng.uniform(-speed, speed, model.n), rng.uniform(-speed, speed, model.n)


# CI runs the same examples every time (a failure there must be reproducible);
# locally hypothesis explores new ones.
from hypothesis import settings as _settings  # noqa: E402

_settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    _settings.load_profile("ci")

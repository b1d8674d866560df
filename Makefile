# Two set-up commands (README): `make demo` and `make test`. Each creates the
# virtual environment .venv on first use and installs robosmc into it.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-long bench fuzz clean

# the tests on both cores (pytest-xdist), one BLAS thread per worker (two workers on two cores: no thread spinning
# on the core the other needs); each module on one worker, the flagship's readers first (tests/conftest.py)
JOBS ?= 2
PYTEST := OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 $(PY) -m pytest -n $(JOBS) --dist loadgroup

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	$(PY) tools/warm_numba.py
	touch $(STAMP)

# the flagship: the LKC Fig. 3 grid and a reduced Slotine Fig. 5 sweep, with their report
demo: $(STAMP)
	$(VENV)/bin/robosmc reproduce flagship --out out/demo

# the browser tests (tests/test_report_html.py) need a Chromium: installed here when missing
test: $(STAMP)
	bash tools/ensure_chromium.sh $(PY)
	$(PYTEST)

# the long tier (pytest -m long): whole reproductions and the slowest end-to-end checks; CI runs it after make test
test-long: $(STAMP)
	bash tools/ensure_chromium.sh $(PY)
	$(PYTEST) -m long

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	$(PY) benchmarks/bench_simulation.py
	$(PY) benchmarks/bench_controllers.py
	$(PY) benchmarks/bench_sweep.py
	$(PY) benchmarks/bench_mujoco.py
	$(PY) benchmarks/bench_lkc_cost.py
	$(PY) benchmarks/bench_startup.py
	$(PY) benchmarks/profile_suction.py
	$(PY) benchmarks/bench_precision_search.py
	$(PY) benchmarks/bench_certifiable_level.py
	$(PY) benchmarks/bench_identification.py
	$(PY) benchmarks/slack_of_bounds.py

# on demand: 10,000 mutated scenario and sweep files through the command line (docs/robustness.md), and every
# line of the README's command-line block run whole
fuzz: $(STAMP)
	$(PY) -m tests.fuzzing --cases 10000
	$(PY) -m tests.fuzz_models --cases 2000
	ROBOSMC_FAULT_EXAMPLES=2000 $(PY) -m pytest tests/test_runtime_faults.py
	ROBOSMC_README_FULL=1 $(PY) -m pytest tests/test_readme.py

clean:
	rm -rf out .pytest_cache .hypothesis

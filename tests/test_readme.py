"""The README's command-line block works as pasted (issue 28, item 1): every line is run, from a copy of the
checkout's ``examples`` folder, through the command line's own entry point; the placeholder line
(``reproduce NAME --out DIR``) is checked through ``robosmc list``, which names every reproduction.

The lines that simulate (``run``, ``sweep``, ``report``, ``design --precision`` and ``--tip-precision``: 7-10 s
each) run whole in ``make fuzz`` (``ROBOSMC_README_FULL=1``); in the default suite they are parsed by the command's
own parser
and the files they name are read and validated, the runs themselves being covered by tests/test_scenario.py
and tests/test_sweep.py on the same examples."""

from __future__ import annotations

import os
import re
import shlex
import shutil
from pathlib import Path

import pytest

from robosmc.cli import _parser, main
from robosmc.experiments.scenario import load_scenario
from robosmc.experiments.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[1]


def _block() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return text.split("## Command line", 1)[1].split("```sh\n", 1)[1].split("```", 1)[0].splitlines()


def command_lines() -> list[str]:
    """The ``robosmc`` lines of the README's "Command line" block, comments dropped."""
    lines = [line.split("  #", 1)[0].strip() for line in _block()]
    return [line for line in lines if line.startswith("robosmc")]


def expected_exit(line: str) -> int:
    """The exit code a line's comment announces (``# exit 3: ...``), else 0."""
    for full in _block():
        if full.split("  #", 1)[0].strip() == line:
            m = re.search(r"#\s*exit (\d+)", full)
            return int(m.group(1)) if m else 0
    raise AssertionError(f"{line!r} is not a line of the README's block")


def test_the_readme_names_its_commands_and_the_environment():
    lines = command_lines()
    assert len(lines) >= 10 and all(line.startswith("robosmc ") for line in lines)
    text = (ROOT / "README.md").read_text()
    assert "source .venv/bin/activate" in text and ".venv/bin/robosmc" in text
    # a line whose comment announces its exit code is held to it (make fuzz runs it whole): --strict's refusal
    strict = [line for line in lines if expected_exit(line)]
    assert strict and all("--strict" in line and expected_exit(line) == 3 for line in strict)


@pytest.mark.parametrize("line", command_lines())
def test_each_command_line_of_the_readme_runs_as_pasted(line, tmp_path, monkeypatch, capsys):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    args = shlex.split(line)[1:]
    if "NAME" in args:  # the placeholder: every name robosmc list prints is a reproduction it takes
        assert main(["list"]) == 0
        names = capsys.readouterr().out.split()
        assert {"flagship", "certificates", "s85-fig5"} <= set(names)
        return
    heavy = args[0] in ("run", "sweep", "report") or "--precision" in args or "--tip-precision" in args
    if heavy and not os.environ.get("ROBOSMC_README_FULL"):
        parsed = _parser().parse_args(args)  # argparse exits 2 on a line it does not take
        assert parsed.command == args[0]
        for f in (a for a in args if a.endswith(".toml")):
            (load_sweep if "sweep" in Path(f).stem else load_scenario)(f)
        return
    if "--scheduler" in args:  # a Dask scheduler's address the reader fills in: the local pool instead
        i = args.index("--scheduler")
        args[i:i + 2] = ["--workers", "1"]
    if args[0] == "report":  # reads a run's folder: the run line's, made first
        assert main(["run", "examples/puma_structural_mode.toml", "--out", "out/run"]) == 0
    if "--resume" in args:  # resumes the sweep the line before started
        assert main(["sweep", "examples/sweep_lkc.toml", "--out", "out/sweep", "--workers", "1"]) == 0
    try:
        code = main(args)
    except SystemExit as exc:  # --version exits through argparse
        code = exc.code
    assert code == expected_exit(line), (line, capsys.readouterr())

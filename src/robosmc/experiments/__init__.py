"""Reproductions and studies, each ``run(out: Path) -> Path`` writing ``out/summary.json``.

``EXPERIMENTS`` maps the names ``robosmc reproduce NAME`` accepts to their
modules and one-line descriptions; :func:`experiment` imports one only when
it is run, so the command line starts without loading every study.
"""

from __future__ import annotations

from importlib import import_module
from pathlib import Path
from typing import Callable

#: name -> (module of robosmc.experiments, what it reproduces)
EXPERIMENTS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "PD against computed torque on the LKC arm with an unknown payload"),
    "s85-sec2": ("s85_sec2", "Slotine (1985) §2: the examples (5)-(10) and the §2.3.1 design"),
    "s85-manipulator": ("s85_manipulator",
                        "Slotine (1985) §3, Appendix: suction control, certificate vs simulation"),
    "lkc-fig3": ("lkc_fig3", "Lee, Kwon & Choi's Fig. 3: the hybrid multirate controller"),
    "s85-fig5": ("s85_fig5", "Slotine (1985) Fig. 5 as a robustness sweep: computed torque vs suction"),
    "flagship": ("flagship", "make demo: the LKC Fig. 3 grid and a reduced Slotine Fig. 5 sweep"),
    "mujoco-validation": ("mujoco_validation", "MuJoCo as the plant: cross-check, third-party arms"),
    "beyond-adaptive": ("beyond_adaptive", "a payload picked up: computed torque, suction (fixed box, estimated "
                        "set), Slotine-Li adaptive, super-twisting"),
    "certificates": ("certificates",
                     "the precision certificate on thirteen arms, two engines, every vertex of the declared box"),
    "tool-tube": ("tool_tube_study", "the tool's guaranteed tube on a pick-and-place path, a payload picked up: "
                  "the Panda and the UR5, two engines, fixed box and on-line estimation"),
    "declare-from-data": ("declare_from_data", "logs of MuJoCo arms with a known truth in, the declaration they "
                          "allow out, and suction designed on it"),
}


def experiment(name: str) -> Callable[[Path], Path]:
    """The ``run`` function of experiment ``name`` (imported now).

    Parameters
    ----------
    name : str
        An experiment name (``robosmc list``).

    Examples
    --------
    >>> experiment("demo").__module__
    'robosmc.experiments.demo'
    """
    if name not in EXPERIMENTS:
        raise KeyError(f"unknown experiment {name!r}; one of {sorted(EXPERIMENTS)}")
    return import_module(f"{__name__}.{EXPERIMENTS[name][0]}").run


__all__ = ["EXPERIMENTS", "experiment"]

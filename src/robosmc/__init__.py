"""robosmc: robust control of robot manipulators by sliding control.

Implements Slotine (1985), *The Robust Control of Robot Manipulators*, and
Lee, Kwon & Choi's hybrid multirate sliding controller, with the models,
simulator and baselines (PD, computed torque) they are compared against.

The layers, top to bottom (imports flow downwards only):
``cli`` -> ``experiments`` -> ``plots``, ``simulation`` -> ``controllers``
-> ``models``, ``trajectories`` -> ``errors``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("robosmc")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.1.0"

__all__ = ["__version__"]

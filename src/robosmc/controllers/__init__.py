"""Controllers: the sampled-controller contract, baselines, sliding laws."""

from .base import Controller, SignalLog, TrackingController
from .baselines import PD, ComputedTorque

__all__ = ["PD", "ComputedTorque", "Controller", "SignalLog", "TrackingController"]

"""Controllers: the sampled-controller contract, baselines, sliding laws."""

from .base import Controller, SignalLog, TrackingController
from .baselines import PD, ComputedTorque
from .lkc import LKCController
from .suction import SuctionController, SuctionDesign
from .sliding import LAWS, SlidingChannel, SlidingController, channel_desired_gain, channel_law, sat, surface

__all__ = [
    "LAWS",
    "LKCController",
    "PD",
    "ComputedTorque",
    "Controller",
    "SignalLog",
    "SlidingChannel",
    "SlidingController",
    "SuctionController",
    "SuctionDesign",
    "TrackingController",
    "channel_law",
    "channel_desired_gain",
    "sat",
    "surface",
]

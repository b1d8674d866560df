"""Controllers: the sampled-controller contract, baselines, sliding laws, and beyond the papers: Slotine–Li
adaptive
sliding control, super-twisting, and suction on a set estimated on line."""

from .adaptive import AdaptiveSliding, slotine_li_regressor
from .base import Controller, ControllerProtocol, Scheduled, SignalLog, TrackingController, as_controller
from .baselines import PD, ComputedTorque
from .estimating import EstimatingSuction
from .lkc import LKCController
from .suction import SuctionController, SuctionDesign, SuctionOptions
from .sliding import LAWS, SlidingChannel, SlidingController, channel_desired_gain, channel_law, sat, surface
from .super_twisting import SuperTwisting, perturbation_rate, super_twisting_gains, super_twisting_step

__all__ = [
    "AdaptiveSliding",
    "LAWS",
    "LKCController",
    "PD",
    "ComputedTorque",
    "EstimatingSuction",
    "Controller",
    "ControllerProtocol",
    "Scheduled",
    "SignalLog",
    "as_controller",
    "SlidingChannel",
    "SlidingController",
    "SuctionController",
    "SuctionDesign",
    "SuctionOptions",
    "SuperTwisting",
    "TrackingController",
    "channel_law",
    "channel_desired_gain",
    "sat",
    "perturbation_rate",
    "slotine_li_regressor",
    "super_twisting_gains",
    "super_twisting_step",
    "surface",
]

"""Design helpers: bandwidth limits, balance conditions, precision bounds (S85 §2)."""

from .balance import (
    BoundaryLayerBound,
    BandwidthFilter,
    DesignValue,
    balance_width,
    dynamic_balance_rate,
    dynamic_balance_step,
    gain_margin_constants,
    initial_boundary_layer,
    layer_width,
    precision_bounds,
    recentre_gain_margin,
    static_boundary_layer,
)
from .lkc import FilterBound, TheoremCheck, TubeSearch, check_theorems, filter_bound, filter_matrix, search_N_M
from .bandwidth import bandwidth_limit, sampling_limit, structural_limit
from .suction import GainMargins, PrecisionPrediction, desired_gain, gain_margins, perron_root, predict_precision

__all__ = [
    "FilterBound",
    "TheoremCheck",
    "TubeSearch",
    "check_theorems",
    "filter_bound",
    "filter_matrix",
    "search_N_M",
    "GainMargins",
    "PrecisionPrediction",
    "desired_gain",
    "gain_margins",
    "perron_root",
    "predict_precision",
    "BandwidthFilter",
    "BoundaryLayerBound",
    "DesignValue",
    "balance_width",
    "bandwidth_limit",
    "dynamic_balance_rate",
    "dynamic_balance_step",
    "gain_margin_constants",
    "initial_boundary_layer",
    "layer_width",
    "precision_bounds",
    "recentre_gain_margin",
    "sampling_limit",
    "static_boundary_layer",
    "structural_limit",
]

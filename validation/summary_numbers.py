"""What summary.json holds of a result: a reproduction or robustness run's tracking metrics as plain numbers
(its analysis window, error and torque peaks, RMSE, peak-to-peak error, saturation, and at the stops of the
pick-and-place its stop errors) and every float rounded to 12 significant digits, NaN and ±inf written as null.
"""

from __future__ import annotations

import math

import numpy as np

import r4pin

from .runs import CASES, RunSpec

__all__: list[str] = []


def _round(value, digits: int = 12):
    """Round floats for summary.json (12 significant digits; NaN/inf as None)."""
    if isinstance(value, dict):
        return {str(k): _round(v, digits) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_round(v, digits) for v in value]
    if isinstance(value, np.ndarray):
        return _round(value.tolist(), digits)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            return None
        return float(f"{v:.{digits}g}")
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


def _case_metrics(spec: RunSpec, result) -> dict:
    trajectory_window = CASES[spec.case]["window"]
    stops = None
    if spec.case == "pick-and-place":
        stops = r4pin.PickAndPlace.paper().stop_times
    m = r4pin.metrics(result, window=trajectory_window, stop_times=stops)
    out = {
        "window_s": list(m.window),
        "samples": m.samples,
        "error_peaks_mm": m.error_peaks.tolist(),
        "rmse_mm": m.rmse.tolist(),
        "rmse_norm_mm": m.rmse_norm,
        "peak_to_peak_percent": m.peak_to_peak_percent.tolist(),
        "reference_peak_to_peak_mm": m.reference_peak_to_peak.tolist(),
        "torque_peaks": m.torque_peaks.tolist(),
        "torque_range": list(m.torque_range),
        "saturation_count": m.saturation_count,
    }
    if stops is not None:
        out["xy_error_peaks_mm"] = list(m.peaks_over((0, 1)))
        out["xy_percent"] = m.percent_over((0, 1))
        out["stop_errors_mm"] = m.stop_errors.tolist()
        out["max_stop_error_mm"] = m.max_stop_error
    return out

"""The check of ``r4pin report --check``: two summaries' numbers compared, each within a relative or absolute
tolerance (the parts of the summary that follow an optimiser's last bits, or a diverging run's, at looser ones,
each with the measured sensitivity it is derived from: :data:`LOOSER`), and an estimate also within a fraction of
its committed standard errors (:data:`STD_FRACTION`).
"""

from __future__ import annotations

import math

__all__ = ["compare_summaries", "STD_FRACTION", "LOOSER"]

#: An estimate (a table with ``theta`` or ``error`` beside its standard errors ``std``) also agrees when
#: every entry is within this fraction of its committed standard error. Why a fraction of σ: the last bit of
#: the simulation changes the measured data by far less than the noise that sets σ (encoder counts that
#: flip, out of hundreds of noisy samples), so it moves the estimate by a small fraction of σ, however
#: ill-conditioned the regressor (σ grows with the conditioning too). Measured, AVX-512 against AVX2 (same
#: code): the quick report's form (b), realistic data, moves by up to 0.023 σ (3.6 % of the value); the full
#: report's DIDIM estimates, whose excitation design (an SLSQP optimum, below) moves too, by up to 0.16 σ;
#: 0.3 leaves about 2×.
STD_FRACTION = 0.3

#: Parts of the summary compared at looser tolerances than the default, and why. The
#: identification's excitation is an SLSQP optimum (r4pin.identification.excitation): its iterates follow
#: the last bits of the objective, so the design, and what is estimated from data simulated along it,
#: moves with round-off elsewhere in the code. Measured: one ulp in the leg kernel's q (atan2(sin q, cos q)
#: against −atan2(c, a) − acos(K/R)) moves the designs' condition numbers by up to 4.4 % (quick report)
#: and 23 % (full report: 11.97 against 9.24 for form (a) dumbbell), and every other identification number by
#: at most 1.6e-5 relative; between an AVX-512 and an AVX2 machine (same code), the full report's DIDIM
#: numbers (σ, standard errors, residuals, the spiral tracked with the identified model) move by up to 0.67 %;
#: the tolerances below leave a margin of 2× and 3×. The identification's
#: physics (parameters recovered from ideal data to 1e-12, the base-parameter rank) is tested against the
#: simulator's truth in tests/test_identification.py, not here.
#:
#: Form (b) on the quick report's realistic data is barely identified (κ ≈ 3e6–3e7, its error tens to hundreds
#: of times the largest true parameter: the report says so; the full report's design makes it κ ≈ 5e2).
#: Between an AVX-512 and an AVX2 machine (same code) its standard
#: errors, residual and payload σ move by up to 2e-3 relative (0.02 leaves 10×), and its cross-validation,
#: which predicts with that estimate, by 1.2 % (0.1 leaves 8×). Its estimates are compared by
#: :data:`STD_FRACTION`; a change over σ ("…_over_std", a difference of two such estimates in units of σ)
#: at 2·STD_FRACTION absolute.
#:
#: The inverse-fidelity search's best point is an L-BFGS-B minimum of a surrogate (r4pin/inference/search.py),
#: and what follows from it (the point simulated there, its residuals and Jacobian, the profiles from the best
#: points, the predictions with the fitted values) moves with it. Its stopping test (scipy's ftol = 2.2e-9,
#: relative, on the sum of squares) lets the end point move by up to about √ftol ≈ 5e-5 relative when round-off
#: elsewhere changes the objective's last bits. Measured: FMA in the generated closed-loop terms (against none)
#: moves the fitted values by 4e-8 and a residual near zero by 1.2e-6 relative; 1e-4 is the bound with a margin of 2.
#:
#: The uncompensated actuator-failure runs ("unchanged": the controller does not know) diverge: the plate leaves
#: the workspace and the run stops. Along a diverging trajectory the instability's growth amplifies round-off, and
#: the peak torques after the failure come from its last samples. Measured: FMA in the generated closed-loop terms
#: (against none) moves one of them by 9e-5 relative (the run's stop sample and error the same); 1e-3 leaves 10×.
#: Entries: (path prefix, part of the path, relative, absolute tolerance); the first that matches applies.
LOOSER = (("/identification/", "condition_number", 0.5, 0.0),
          ("/identification/", "_over_std", 0.0, 2 * STD_FRACTION),
          ("/identification/cross_validation/form_b/", "", 0.1, 0.0),
          ("/identification/", "form_b", 0.02, 0.0),
          ("/identification/", "", 0.02, 0.0),
          ("/inverse_fidelity/sets/", "", 1e-4, 0.0),
          ("/failure/cases/", "/unchanged/torque_peaks_after", 1e-3, 0.0))


def _tolerances(path: str, rtol: float, atol: float) -> tuple[float, float]:
    """(relative, absolute) tolerance of the number at ``path`` (:data:`LOOSER`)."""
    for prefix, part, loose_r, loose_a in LOOSER:
        if path.startswith(prefix) and part in path:
            return max(rtol, loose_r), max(atol, loose_a)
    return rtol, atol


def _within_std(fresh, committed, std) -> bool:
    """True if the estimate ``fresh`` is within :data:`STD_FRACTION` of the standard errors ``std`` of
    ``committed`` in every entry (lists of the same length; False otherwise)."""
    lists = (fresh, committed, std)
    if not all(isinstance(v, list) for v in lists) or len({len(v) for v in lists}) != 1:
        return False
    try:
        return all(abs(a - b) <= STD_FRACTION * s for a, b, s in zip(fresh, committed, std, strict=True))
    except TypeError:  # a None (not finite) or a nested entry: compared number by number instead
        return False


def compare_summaries(fresh: dict, committed: dict, rtol: float = 1e-6, atol: float = 1e-9, path: str = "") -> list:
    """Differences between two summaries' numbers (versions ignored); [] when they agree.

    Numbers agree within ``rtol`` (relative) or ``atol``; the parts named in :data:`LOOSER` at theirs, and
    an estimate also within :data:`STD_FRACTION` of its standard errors."""
    diffs = []
    if isinstance(committed, dict):
        if not isinstance(fresh, dict):
            return [f"{path}: not a table any more"]
        for k in committed:
            if path == "" and k == "versions":
                continue
            if k not in fresh:
                diffs.append(f"{path}/{k}: missing from the fresh run")
            elif k in ("theta", "error") and _within_std(fresh[k], committed[k], committed.get("std")):
                continue
            else:
                diffs += compare_summaries(fresh[k], committed[k], rtol, atol, f"{path}/{k}")
        for k in fresh:
            if k not in committed and not (path == "" and k == "versions"):
                diffs.append(f"{path}/{k}: new in the fresh run")
        return diffs
    if isinstance(committed, list):
        if not isinstance(fresh, list) or len(fresh) != len(committed):
            return [f"{path}: length or type changed"]
        for i, (a, b) in enumerate(zip(fresh, committed, strict=True)):
            diffs += compare_summaries(a, b, rtol, atol, f"{path}[{i}]")
        return diffs
    if isinstance(committed, float) or isinstance(fresh, float):
        rel, absolute = _tolerances(path, rtol, atol)
        if committed is None or fresh is None or not math.isclose(fresh, committed, rel_tol=rel, abs_tol=absolute):
            diffs.append(f"{path}: committed {committed}, fresh {fresh}")
        return diffs
    if fresh != committed:
        diffs.append(f"{path}: committed {committed!r}, fresh {fresh!r}")
    return diffs

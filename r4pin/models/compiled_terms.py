"""The closed-loop plant's generated terms as r4pin runs them: :func:`reduced_terms`.

r4pin/_generated/r4_tree_terms.py (tools/codegen) holds Pinocchio's ``crba`` and ``rnea`` on the R4's tree as
one straight-line function; :mod:`r4pin.models.tree_terms` says what it computes and reads its parameter vector
from a model. Here that function's source is compiled by LLVM directly (:mod:`r4pin.models._straight_line`: the
same operations in the same order, with the generated function's fast-math flags), not typed by numba operation
by operation; under ``NUMBA_DISABLE_JIT`` it is the generated function itself, run as Python. This module
imports neither Pinocchio nor anything that does (the compiled plant's kernels import it).
"""

from __future__ import annotations

from numba import config, njit

from .._generated import r4_tree_terms as _generated
from . import _straight_line

__all__ = ["reduced_terms"]

if config.DISABLE_JIT:
    reduced_terms = _generated.reduced_terms
else:
    # the generated source compiled by LLVM directly (r4pin.models._straight_line: the same operations in the same
    # order, with the generated function's fast-math flags), not typed by numba operation by operation
    _compiled_terms = _straight_line.intrinsic(_generated.reduced_terms,
                                               flags=tuple(_generated.reduced_terms.targetoptions["fastmath"]))

    @njit(cache=True)
    def reduced_terms(p, q, cs, v, s, a0, out):
        """M = Sᵀ·M_t(q)·S and h = Sᵀ·rnea(q, v, a0) into out (9,) = (M00, M01, M02, M11, M12, M22, h0, h1, h2)
        in kg and N: the generated function (r4pin/_generated/r4_tree_terms.py, its docstring gives the arguments),
        compiled from its source by LLVM. The arrays float64 and C-contiguous."""
        _compiled_terms(p, q, cs, v, s, a0, out)

"""r4pin.models._straight_line: a straight-line function's source compiled by LLVM directly.

Reference: the same function run as Python. Without fast-math flags every LLVM instruction it emits is one
IEEE-754 double operation, as each Python float operation is, in the same order (x86-64 and AArch64 do double
arithmetic in double registers), so the results are equal to the bit; the closed-loop terms' own check, with
the generated code's "contract" flag and an FMA's different rounding, is in tests/test_generated_terms.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from r4pin.models._straight_line import StraightLineError, intrinsic


def every_construct(p, m, out):
    """All the accepted kinds of statement and expression."""
    a = p[0]
    b = p[1]
    c = m[1, 2]
    t = a * b + c / 3.0 - 2 * a
    t = -t
    u = 1e-3 if t < 1e-3 else t
    w = b if a >= c else -c
    y = t * t
    y += u - w
    out[0] = y
    out[1] = -0.0 * a
    out[2] = u / b


COMPILED = intrinsic(every_construct)


@njit(cache=True)
def _call(p, m, out):
    COMPILED(p, m, out)


@pytest.mark.parametrize("seed", range(5))
def test_the_compiled_source_gives_what_python_gives_to_the_bit(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        p = rng.normal(size=2) * 10.0 ** rng.integers(-3, 4, size=2)
        m = rng.normal(size=(3, 4))  # a row stride (4) other than the columns read (2)
        if rng.random() < 0.2:
            p[0] = 0.0  # signed zeros: -0.0 * 0.0 and the negation of a zero
        compiled, python = np.empty(3), np.empty(3)
        _call(p, m, compiled)
        every_construct(p, m, python)
        assert compiled.tobytes() == python.tobytes()


def test_arrays_that_are_not_c_contiguous_float64_are_refused_by_numba():
    with pytest.raises(TypingError):
        _call(np.zeros(2), np.zeros((4, 3)).T, np.empty(3))  # a transposed view: layout F
    with pytest.raises(TypingError):
        _call(np.zeros(2, dtype=np.float32), np.zeros((3, 4)), np.empty(3))


def _loop(p, out):
    for i in range(3):
        out[i] = p[i]


def _call_in_it(p, out):
    out[0] = abs(p[0])


def _variable_index(p, out):
    i = 1
    out[0] = p[i]


def _chained(p, out):
    out[0] = p[0] if p[0] < p[1] < p[2] else p[1]


def _unassigned(p, out):
    out[0] = y  # noqa: F821


@pytest.mark.parametrize("function, what", [(_loop, "For"), (_call_in_it, "Call"), (_variable_index, "index"),
                                            (_chained, "one comparison"), (_unassigned, "before it is assigned")])
def test_what_is_not_straight_line_arithmetic_is_refused_at_once_naming_the_line(function, what):
    with pytest.raises(StraightLineError, match=f"{function.__name__}, line [0-9]+: .*{what}"):
        intrinsic(function)

"""The adversarial suite (issue 19): every public entry, driven by hypothesis with plausible and hostile inputs.

A case passes when each call returns a finite result consistent with something independent of the call (see
tests/adversarial_cases.py, tests/adversarial_api.py) or raises an :class:`r4pin.R4Error`. Generic exceptions,
non-finite or inconsistent results fail. Deterministic (``derandomize``, no example database) so that CI sees
the same examples on every run; every example has a deadline and a watchdog ends the process if a call never
returns (a LAPACK hang cannot be interrupted from Python).

tests/adversarial_harness.py runs the same cases with many more examples, each call in a killable worker, and
prints the table of outcomes.
"""

from __future__ import annotations

import faulthandler

import pytest
from adversarial_api import API_CASES
from adversarial_cases import CASES
from adversarial_values import OK, TYPED, classify
from hypothesis import HealthCheck, given, settings

ALL_CASES = CASES + API_CASES
#: the watchdog: a case whose examples have not finished after this long ends the test process [s]
WATCHDOG = 600.0


def _settings(examples: int, deadline: float):
    return settings(max_examples=examples, deadline=deadline * 1000.0, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck), print_blob=False)


@pytest.fixture
def watchdog():
    faulthandler.dump_traceback_later(WATCHDOG, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


def test_every_case_says_why_it_has_fewer_examples():
    for case in ALL_CASES:
        assert case.examples >= 1000 or case.why, case.name
    assert len({c.name for c in ALL_CASES}) == len(ALL_CASES)


@pytest.mark.parametrize("case", ALL_CASES, ids=[c.name for c in ALL_CASES])
def test_finite_and_consistent_or_typed_error(case, watchdog):
    case.warm()

    @_settings(case.examples, case.deadline)
    @given(case.strategy)
    def run(args):
        outcome, detail = classify(case, args)
        assert outcome in (OK, TYPED), f"{case.name}: {outcome}: {detail}\nargs: {args!r}"

    run()

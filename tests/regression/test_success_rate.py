"""The success-rate regression check: a fixed, seeded set of planner-only scenes (``cases.py``).

A case succeeds when the planner gives a grasp within two views whose open hand and approach stay
above the true table and outside the true object, touch no observed point, and whose pad contacts
reach force closure with at most ``MU_MAX`` friction on the true mesh. The share of successes must
not fall under ``SUCCESS_FLOOR``, a little under what main achieves today; raise it when the
planner improves (the failure message says when the known failures pass).
"""

from __future__ import annotations

import pytest

from tests.regression.cases import all_cases
from tests.regression.outcome import MU_MAX, Outcome, judge

# Measured on main when this check was written: 61 of 68 cases (89.7 %). Raise as the planner improves.
SUCCESS_FLOOR = 0.85
# The cases that fail on main today (why, at the time): a failure outside this set is a regression.
KNOWN_FAILURES = {
    "17-sport_water_bottle",   # no collision-free grasp in either view
    "19-sport_water_bottle",   # no collision-free grasp in either view
    "40-box_40x40x40",         # across the cube's corners: needs mu 0.92
    "42-box_40x40x40",         # across the cube's corners: needs mu 0.94
    "43-sport_water_bottle",   # no collision-free grasp in either view
    "55-cylinder_r25-lying",   # lying low: every hand pose too close to the table
    "59-box_60x50x150",        # one pad on an edge: needs mu 1.16
}


@pytest.fixture(scope="module")
def outcomes(params, spec) -> dict[str, tuple[Outcome, bool]]:
    return {case.name: (judge(case, params, spec), case.expects_two_views) for case in all_cases()}


def describe(failures: list[Outcome]) -> str:
    return "\n".join(f"  {o.name} ({o.views} view(s)): {o.why}" for o in failures) or "  none"


def test_success_rate_stays_above_the_floor(outcomes):
    results = [o for o, _ in outcomes.values()]
    rate = sum(o.success for o in results) / len(results)
    failed = [o for o in results if not o.success]
    regressed = [o for o in failed if o.name not in KNOWN_FAILURES]
    fixed = sorted(KNOWN_FAILURES - {o.name for o in failed})
    assert rate >= SUCCESS_FLOOR, (
        f"success rate {rate:.1%} ({len(results) - len(failed)} of {len(results)}) is under the floor "
        f"{SUCCESS_FLOOR:.0%} (mu <= {MU_MAX} on the true mesh)\nregressed (passed when the floor was set):\n"
        f"{describe(regressed)}\nknown failures:\n{describe([o for o in failed if o.name in KNOWN_FAILURES])}"
        + (f"\nnow passing, once known failures: {fixed}" if fixed else ""))


def test_two_view_cases_take_the_second_view_and_grasp(outcomes):
    """Wide or rotated boxes: the first view has no balanced grasp, step H's view gives one."""
    two_view = [o for o, expects in outcomes.values() if expects]
    assert len(two_view) >= 6
    one_view = [o.name for o in two_view if o.views != 2]
    assert not one_view, f"grasped from the first view, where no balanced grasp exists: {one_view}"
    failed = [o for o in two_view if not o.success]
    assert not failed, f"two-view cases that regressed:\n{describe(failed)}"

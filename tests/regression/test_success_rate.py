"""The success-rate regression check: a fixed, seeded set of planner-only scenes (``cases.py``).

A case succeeds when the planner gives a grasp within two views whose open hand and approach clear
the true table by ``TABLE_MARGIN_M`` and stay outside the true object, touch no observed point, and
whose pad contacts reach force closure with at most ``MU_MAX`` friction on the true mesh. The share
of successes must not fall under ``SUCCESS_FLOOR``, a little under what main achieves today; raise
it when the planner improves (the failure message says when known failures pass). Hitting the
scene is never allowed, whatever the rate.
"""

from __future__ import annotations

import pytest

from tests.regression.cases import all_cases
from tests.regression.outcome import MU_MAX, Outcome, judge

# The planners checked: the default and the paper's reference (services/planner/registry.py).
PLANNERS = ("multi_approach", "force_balance")
# Measured on main when this check was written (see KNOWN_FAILURES); raise as the planners improve.
SUCCESS_FLOOR = {"multi_approach": 0.88, "force_balance": 0.85}
# The cases that failed on main then (why, at the time): a failure outside these is a regression.
KNOWN_FAILURES = {
    "multi_approach": {            # 63 of 68 (92.6 %)
        "17-sport_water_bottle",   # no sound grasp from any approach in either view
        "19-sport_water_bottle",   # no sound grasp from any approach in either view
        "24-box_40x40x40",         # across the small cube's corners: needs mu 0.90
        "43-sport_water_bottle",   # no sound grasp from any approach in either view
        "59-box_60x50x150",        # one pad on an edge: needs mu 1.16
    },
    "force_balance": {             # 60 of 68 (88.2 %)
        "17-sport_water_bottle",   # no collision-free grasp in either view
        "19-sport_water_bottle",   # no collision-free grasp in either view
        "25-cylinder_r25-lying",   # lying low: every hand pose too close to the table
        "40-box_40x40x40",         # across the cube's corners: needs mu 0.92
        "42-box_40x40x40",         # across the cube's corners: needs mu 0.94
        "43-sport_water_bottle",   # no collision-free grasp in either view
        "55-cylinder_r25-lying",   # lying low: every hand pose too close to the table
        "59-box_60x50x150",        # one pad on an edge: needs mu 1.16
    },
}


@pytest.fixture(scope="module", params=PLANNERS)
def outcomes(request, params, spec) -> tuple[str, dict[str, tuple[Outcome, bool]]]:
    planner = request.param
    return planner, {case.name: (judge(case, planner, params, spec), case.expects_two_views) for case in all_cases()}


def describe(failures: list[Outcome]) -> str:
    return "\n".join(f"  {o.name} ({o.views} view(s)): {o.why}" for o in failures) or "  none"


def test_success_rate_stays_above_the_floor(outcomes):
    planner, by_case = outcomes
    results = [o for o, _ in by_case.values()]
    rate = sum(o.success for o in results) / len(results)
    failed = [o for o in results if not o.success]
    known = KNOWN_FAILURES[planner]
    regressed = [o for o in failed if o.name not in known]
    fixed = sorted(known - {o.name for o in failed})
    assert rate >= SUCCESS_FLOOR[planner], (
        f"{planner}: success rate {rate:.1%} ({len(results) - len(failed)} of {len(results)}) is under the floor "
        f"{SUCCESS_FLOOR[planner]:.0%} (mu <= {MU_MAX} on the true mesh)\nregressed (passed when the floor was set):\n"
        f"{describe(regressed)}\nknown failures:\n{describe([o for o in failed if o.name in known])}"
        + (f"\nnow passing, once known failures: {fixed}" if fixed else ""))


def test_no_planned_hand_touches_the_true_table_or_object(outcomes):
    """Safety is not a rate: no grasp a planner gives may bring the open hand or its approach within
    TABLE_MARGIN_M of the true table, into the true object, or onto an observed point."""
    planner, by_case = outcomes
    unsafe = [o for o, _ in by_case.values() if o.unsafe]
    assert not unsafe, f"{planner}: grasps that would hit the scene:\n" + "\n".join(f"  {o.name}: {o.unsafe}" for o in unsafe)


def test_every_ranked_grasp_passes_the_xoz_balance(outcomes, params):
    """Step G is a hard check, not a score: no grasp any planner ranks may have |Z1 - Z2| at or
    over ``xoz_diff_max_m`` (eq. 6), whichever approach found it."""
    planner, by_case = outcomes
    unbalanced = {o.name: [round(d * 1000, 2) for d in o.xoz_diffs_m if not d < params.xoz_diff_max_m]
                  for o, _ in by_case.values()}
    unbalanced = {name: mm for name, mm in unbalanced.items() if mm}
    assert not unbalanced, (f"{planner}: ranked grasps over the XOZ limit {params.xoz_diff_max_m * 1000:.1f} mm "
                            f"(|Z1-Z2| in mm): {unbalanced}")


def test_two_view_cases_grasp_within_two_views(outcomes):
    """Wide or rotated boxes: the paper's planner has no balanced grasp in the first view and takes
    step H's view; every planner must grasp them within two views."""
    planner, by_case = outcomes
    two_view = [o for o, expects in by_case.values() if expects]
    assert len(two_view) >= 6
    if planner == "force_balance":
        one_view = [o.name for o in two_view if o.views != 2]
        assert not one_view, f"grasped from the first view, where no balanced grasp exists: {one_view}"
    failed = [o for o in two_view if not o.success]
    assert not failed, f"{planner}: two-view cases that regressed:\n{describe(failed)}"

"""The ranked-list diagnostics of the planner-only evaluator (``zgrasp.bench.ranking``), on records made here."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.offline import summarize
from zgrasp.bench.ranking import ALL_PARTS, first_sound_ranks, part_separations, separation


def record(sound: list[bool], parts: list[dict[str, float]]) -> dict:
    return {"planner": "p", "object": "o", "category": "c", "success": bool(sound and sound[0]),
            "first_view_success": bool(sound and sound[0]), "verdict": "sound" if sound and sound[0] else "x",
            "views": 1, "plan_ms": [1.0], "ranked_sound": sound, "ranked_score_parts": parts}


def test_separation_is_the_chance_a_sound_grasp_costs_less():
    assert separation(np.array([0.1, 0.2]), np.array([0.3, 0.4])) == 1.0
    assert separation(np.array([0.3, 0.4]), np.array([0.1, 0.2])) == 0.0
    assert separation(np.array([1.0, 1.0]), np.array([1.0])) == 0.5          # ties count half
    assert separation(np.array([0.1, 0.3]), np.array([0.2])) == 0.5          # one pair each way
    rng = np.random.default_rng(0)
    a, b = rng.random(40), rng.random(30) + 0.3
    pairs = np.mean(a[:, None] < b[None]) + 0.5 * np.mean(a[:, None] == b[None])
    assert separation(a, b) == pytest.approx(pairs)
    assert separation(np.zeros(0), b) is None


def test_first_sound_ranks_count_where_the_first_sound_grasp_sits():
    records = [record([True, False], [{}, {}]), record([False, False, True], [{}] * 3),
               record([False], [{}]), record([], [])]
    assert first_sound_ranks(records) == {1: 1, 3: 1, 0: 1}   # the list with no grasp is left out


def test_part_separations_find_the_part_that_orders_sound_first():
    # "good" is lower on every sound grasp, "noise" says nothing, "bad" is lower on the unsound ones
    records = [record([True, False], [{"good": 0.1, "noise": 1.0, "bad": 2.0}, {"good": 0.9, "noise": 1.0, "bad": 0.5}]),
               record([False, True], [{"good": 0.8, "noise": 1.0, "bad": 0.1}, {"good": 0.2, "noise": 1.0, "bad": 3.0}])]
    got = part_separations(records)
    assert list(got) == ["good", "noise", "bad", ALL_PARTS]
    assert got["good"] == 1.0 and got["noise"] == 0.5 and got["bad"] == 0.0
    assert got[ALL_PARTS] == 0.0          # the sum follows "bad", the largest part
    s = summarize(records)["p"]
    assert s["first_sound_rank"] == {"1": 1, "2": 1}
    assert s["score_part_separation"] == got


def test_no_parts_no_separation():
    assert part_separations([record([True, False], [{}, {}])]) == {}
    assert part_separations([record([True, True], [{"a": 1.0}, {"a": 2.0}])]) == {"a": None, ALL_PARTS: None}

"""How well a planner's ranked list and its score tell sound grasps from unsound ones.

The planner-only evaluator judges every grasp of a plan's ranked list on the true mesh
(``ranked_sound``) and keeps each grasp's score parts (``ranked_score_parts``: costs, 0 is ideal;
``zgrasp.services.planner.antipodal.score_parts``). From those records:

- the rank of the first sound grasp in each list (the first is the one the episode is judged on,
  so a list whose sound grasp sits lower shows what a better order could still win);
- per score part, the separation of the sound ranked grasps from the unsound ones: the chance that
  a sound grasp, drawn at random, has a lower cost in that part than an unsound one (ties count
  half; the area under the ROC curve). 0.5 is no better than chance; 1.0 orders them perfectly.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
from scipy.stats import mannwhitneyu

ALL_PARTS = "all parts (the score)"


def first_sound_ranks(records: list[dict]) -> Counter:
    """Episodes by the rank (1 = first) of the first sound grasp of their ranked list; 0 counts the
    lists with no sound grasp, episodes with no ranked grasp are left out."""
    ranks: Counter = Counter()
    for r in records:
        sound = r.get("ranked_sound", [])
        if sound:
            ranks[sound.index(True) + 1 if any(sound) else 0] += 1
    return ranks


def separation(sound_costs: np.ndarray, unsound_costs: np.ndarray) -> float | None:
    """The chance that a sound grasp's cost is lower than an unsound one's (ties: half), over every
    pair; None when either side is empty."""
    if len(sound_costs) == 0 or len(unsound_costs) == 0:
        return None
    higher_unsound = mannwhitneyu(unsound_costs, sound_costs).statistic   # pairs with the unsound costlier, ties half
    return float(higher_unsound / (len(sound_costs) * len(unsound_costs)))


def part_separations(records: list[dict]) -> dict[str, float | None]:
    """:func:`separation` of every score part over the ranked grasps of ``records`` (in the order
    the parts first appear), and of their sum (:data:`ALL_PARTS`: the score's own order)."""
    costs: dict[str, tuple[list[float], list[float]]] = {}
    for r in records:
        for sound, parts in zip(r.get("ranked_sound", []), r.get("ranked_score_parts", [])):
            for name, cost in [*parts.items(), (ALL_PARTS, sum(parts.values()))] if parts else []:
                costs.setdefault(name, ([], []))[0 if sound else 1].append(float(cost))
    return {name: separation(np.array(s), np.array(u)) for name, (s, u) in costs.items()}

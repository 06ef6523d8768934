"""``grasp bench``: evaluation over objects x seeded poses, planners against baselines, with a report.

See :mod:`zgrasp.bench.cli` for the command, :mod:`zgrasp.bench.runner` for the scale-out over
Zenoh, :mod:`zgrasp.bench.metrics` and :mod:`zgrasp.bench.force_closure` for what is measured and
:mod:`zgrasp.bench.report` for the report. :mod:`zgrasp.bench.offline` (``grasp bench --offline``)
is the planner-only evaluator: ray-cast clouds (:mod:`zgrasp.bench.raycast`), grasps judged on the
true mesh (:mod:`zgrasp.bench.grasp_check`), no physics. Objects: the library, the procedural
family (``procedural:heldout:N``) and mesh files (``services/sim/README.md``).
"""

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """``grasp bench`` (imported on call, so ``python -m zgrasp.bench.cli`` loads its module once)."""
    from zgrasp.bench.cli import main as run

    return run(argv)

"""``grasp bench``: evaluation over objects x seeded poses, planners against baselines, with a report.

See :mod:`zgrasp.bench.cli` for the command, :mod:`zgrasp.bench.runner` for the scale-out over
Zenoh, :mod:`zgrasp.bench.metrics` and :mod:`zgrasp.bench.force_closure` for what is measured and
:mod:`zgrasp.bench.report` for the report.
"""

from zgrasp.bench.cli import main

__all__ = ["main"]

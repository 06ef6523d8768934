"""Rerun layouts shared by the recordings of more than one process: the planner's panels appear
both in an episode (the executive's blueprint) and in ``grasp plan --rrd``."""

from __future__ import annotations

import rerun.blueprint as rrb

PLANNER = "/planner"


def planner_views(prefix: str = PLANNER) -> list[rrb.View | rrb.Container]:
    """The planner's figures: the object frame (Fig. 2d) beside the XOY hull, zone and best region
    (Fig. 2f-h, 6), and the XOY force-balance δ per rectangle (Fig. 5)."""
    return [
        rrb.Horizontal(
            rrb.Spatial3DView(name="planner: object frame (Fig. 2d)", origin=f"{prefix}/object_frame"),
            rrb.Spatial2DView(name="planner: XOY hull, zone, best region (Fig. 2f-h, 6)", origin=f"{prefix}/xoy"),
        ),
        rrb.BarChartView(name="planner: XOY force balance δ per rectangle (Fig. 5)", origin=f"{prefix}/force_balance/curve"),
    ]


def plan_blueprint(prefix: str = PLANNER) -> rrb.Blueprint:
    """One plan on its own: the world (cloud, table, grasp) beside the planner's figures and its summary."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="planner: world (cloud, table, grasp)", origin="/",
                              contents=[f"+ {prefix}/world/**"]),
            rrb.Vertical(*planner_views(prefix), rrb.TextDocumentView(name="plan", origin=f"{prefix}/summary"),
                         row_shares=[3, 2, 1]),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )

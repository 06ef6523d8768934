"""The Rerun layout of an episode recording, for a person opening it in the viewer."""

from __future__ import annotations

import rerun.blueprint as rrb


def episode_blueprint() -> rrb.Blueprint:
    """World 3-D view beside the planner's panels, the search curve, gripper width and the event log."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="world: scene, cloud, grasp, arm path", origin="/"),
            rrb.Vertical(
                rrb.Spatial2DView(name="planner: XOY projection, hull, zone", origin="/planner/xoy"),
                rrb.TimeSeriesView(name="planner: XOY force-balance search (Fig. 5)", origin="/planner/force_balance"),
                rrb.TimeSeriesView(name="gripper width (m)", origin="/gripper"),
                rrb.TextLogView(name="episode events", origin="/executive"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )

"""The Rerun layout of an episode recording, for a person opening it in the viewer."""

from __future__ import annotations

import rerun.blueprint as rrb

from zgrasp.common.blueprint import planner_views


def episode_blueprint() -> rrb.Blueprint:
    """World view beside the planner's panels (Fig. 2 object frame and XOY, Fig. 5 search), the
    gripper width and the event log."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="world: scene, cloud, grasp, arm path", origin="/",
                              contents=["+ /**", "- /planner/object_frame/**"]),
            rrb.Vertical(
                *planner_views(),
                rrb.TimeSeriesView(name="gripper width (m)", origin="/gripper/width_m"),
                rrb.TextLogView(name="episode events", origin="/", contents=["+ /executive/**", "+ /sim/verdict"]),
                row_shares=[3, 2, 1, 2],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )

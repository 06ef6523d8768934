"""Planner parameters: one pydantic model, units in every name, the paper's meaning in each description.

Defaults are for the docs/DESIGN.md gripper (``config/gripper_spec.toml``, read through
:func:`zgrasp.common.gripper.load_gripper_spec`) and a Kinect/Xtion-class depth sensor.
Load with :func:`zgrasp.common.config.load_params` (TOML file, then ``--set name=value`` overrides).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, NonNegativeFloat, NonNegativeInt, PositiveFloat, PositiveInt, model_validator

from zgrasp.common.config import CONFIG_DIR, load_params
from zgrasp.common.gripper import GripperSpec, load_gripper_spec


class PlannerParams(BaseModel):
    """Every tunable number of the planner (steps A-H of the paper). Metres, radians, counts."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    planner: str = Field(
        "multi_approach", description="Planner used when a request names none (services/planner/registry.py): "
                                      "multi_approach (ranked, several approaches) or force_balance (the paper's).")

    # --- the hand (the paper's grasping range and hand width come from the one gripper spec) ---
    gripper: GripperSpec = Field(default_factory=load_gripper_spec, description="Gripper geometry (docs/DESIGN.md TCP frame).")
    grasp_range_m: PositiveFloat | None = Field(
        None, description="Paper's grasping range (steps E, H): the largest graspable width. None: the gripper's max opening.")
    hand_width_m: PositiveFloat | None = Field(
        None, description="Paper's w_hand (step F): rectangle length along Y. None: the gripper's pad width.")
    finger_clearance_m: NonNegativeFloat = Field(
        0.006, description="Opening beyond the object width on each side: opening = width + 2 x this, capped at the range.")
    far_pad_slack_share: float = Field(
        1.0, ge=0.0, le=1.0, description="multi_approach, off the paper's frame: the pad on the far side from the "
        "camera opens by this share of the opening's slack (max opening less the grasp's) times how much the closing "
        "runs along the view, the near pad staying put (0: both at finger_clearance_m). Planner-only on 300 train "
        "shapes seen from 40 degrees up: 250 -> 261 sound, the hand into the object 18 -> 5 (and 247 -> 256 on 300 "
        "more); from the survey view 737 -> 738 of 800; in physics 182 -> 181 of 200, from 40 degrees 178 -> 179.")
    min_finger_clearance_m: NonNegativeFloat = Field(
        0.002, description="Step E: a scan line is graspable when its width <= range - 2 x this (the pads must pass the edges).")

    # --- A. acquisition: sensor model and filters ---
    sensor_min_range_m: PositiveFloat = Field(
        0.25, description="Step A distance filter and step H's R: nearest valid depth (z, optical frame) of a wrist "
                          "RGB-D camera (Kinect-class sensors start nearer 0.5 m, as the paper says: set it so).")
    sensor_max_range_m: PositiveFloat = Field(
        1.5, description="Step A distance filter: points deeper than this are 'far from the 3D sensor' and dropped.")
    depth_noise_at_1m_m: NonNegativeFloat = Field(
        0.006, description="Kinect-class depth noise model sigma(z) = this x z^2 (m at z = 1 m); sets the table margin.")
    voxel_size_m: PositiveFloat = Field(0.003, description="Step A down sampling: voxel edge; one centroid per voxel.")
    ransac_sample_points: PositiveInt = Field(
        4000, description="Step A: points (evenly strided) the table RANSAC scores hypotheses on; the plane then classifies all.")
    ransac_max_iterations: PositiveInt = Field(
        400, description="Step A/H RANSAC: hypothesis budget (early stop usually far sooner).")
    ransac_batch: PositiveInt = Field(32, description="RANSAC hypotheses scored per vectorised batch.")
    ransac_confidence: float = Field(0.999, gt=0, lt=1, description="RANSAC early stop: probability of an all-inlier sample.")
    ransac_seed: int = Field(0, description="Seed of every RANSAC, so plans repeat exactly.")
    table_inlier_threshold_m: PositiveFloat = Field(0.006, description="Step A RANSAC: distance to the plane counted as table.")
    table_max_tilt_rad: PositiveFloat = Field(
        0.35, description="Step A: the table normal is within this of world +z (the world is z up; the height is detected).")
    table_min_fraction: float = Field(
        0.05, gt=0, le=1, description="Step A: least share of valid points on the plane for it to count as the table.")
    object_min_height_m: PositiveFloat = Field(
        0.010, description="Step A: points nearer the table plane than this (or 3 sigma of depth noise) are table.")
    object_max_height_m: PositiveFloat = Field(0.50, description="Step A: points higher above the table than this are ignored.")
    cluster_gap_m: PositiveFloat = Field(
        0.012, description="Step A: points closer than this join one cluster; clusters apart by 2x this never do.")
    voxel_min_neighbours: int = Field(
        2, ge=0, le=26, description="Step A: voxels with fewer occupied neighbours (of 26) are stray points, dropped.")
    cluster_min_points: PositiveInt = Field(30, description="Step A: least voxels for a cluster to be an object.")
    small_object_min_points: PositiveInt | None = Field(
        15, description="multi_approach step A: when no cluster reaches cluster_min_points, the central one of at "
                        "least this many voxels is the object (a box 15 mm across seen from 0.8 m); None: none.")
    obstacle_min_points: PositiveInt = Field(3, description="Collision: least voxels for a cluster to count as an obstacle.")
    stacked_cluster_min_share: float | None = Field(
        0.5, gt=0, le=1, description="multi_approach step A: a cluster (>= obstacle_min_points voxels) whose "
                                     "footprint on the table and the object's overlap, this share of the smaller one's "
                                     "voxels within stacked_cluster_margin_m of the other's, is part of the object "
                                     "(seen from high above, a bottle's neck top is a depth jump away from its "
                                     "shoulder; None: never).")
    stacked_cluster_margin_m: NonNegativeFloat = Field(
        0.006, description="multi_approach step A: the larger of the two footprints grown by this for stacked_cluster_min_share.")

    # --- C. object frame ---
    degenerate_axis_rad: PositiveFloat = Field(
        0.65, description="Step C: when the principal axis is within this of the sensor direction, eq. (1) is (near) "
                         "degenerate: X = OcPs x OcPp shrinks and XOY no longer shows what the sensor saw; Y is then the "
                         "principal axis of the cloud across the view ray (so Z is the view direction).")
    axis_min_elongation: PositiveFloat = Field(
        2.0, description="Step C: the principal axis is used when its variance is at least this many times the "
                         "second one; a squat cloud has no reliable axis and Y is the table normal instead.")
    axis_up_min_cos: float = Field(
        0.5, ge=0, le=1, description="Step C sign of Y: up (world +z) when |Y.z| >= this, else toward the image's right.")

    # --- D. contour ---
    hull_cell_m: PositiveFloat = Field(
        0.003, description="Step D: XOY grid cell; one point per cell makes the hull independent of point density.")
    hull_alpha_m: PositiveFloat = Field(
        0.009, description="Step D concave hull: Delaunay triangles with circumradius above this are dropped (alpha shape).")
    hull_max_points: PositiveInt = Field(
        30000, description="Step D: at most this many raw object points (evenly strided) are projected for the hull.")
    hull_band_cells: PositiveInt = Field(
        2, description="Step D: cells within this many of an empty cell feed Delaunay (deeper cells cannot shape the hull).")

    # --- E. graspable zone ---
    scan_step_m: PositiveFloat = Field(0.002, description="Paper's delta y, eq. (2): spacing of the scan lines y = ymin + n dy.")

    # --- F. force balance on XOY ---
    xoy_angle_tie_rad: NonNegativeFloat = Field(
        0.0005, description="Step F: rectangles within this of the best delta count as equally balanced; nearest Oc wins.")
    max_grasp_candidates: PositiveInt = Field(
        40, description="Steps F-G: rectangles tried in order of delta before the view is given up.")
    candidate_min_spacing_m: NonNegativeFloat = Field(
        0.004, description="Steps F-G: a rectangle whose centre is this close to one already tried (and failed) is "
                           "skipped; neighbours that overlap that much fail the same way.")

    # --- G. force balance on XOZ ---
    xoz_diff_max_m: PositiveFloat = Field(0.010, description="Paper's Zdif_max: accept when |Z1 - Z2| is below this.")
    xoz_boundary_band_m: PositiveFloat = Field(
        0.004, description="Step G: object points within this of a fitted side line are that side's boundary points.")

    # --- grasp pose and collision ---
    pad_past_contact_m: float = Field(
        0.014, description="TCP depth: the pads' centre goes up to this far past the contact line (Z1+Z2)/2 along the approach.")
    pad_contact_margin_m: NonNegativeFloat = Field(
        0.006, description="TCP depth: the contact line stays at least this far inside the pad at either end.")
    depth_samples: PositiveInt = Field(8, description="TCP depths tried, deepest first, when the preferred one collides.")
    table_clearance_m: NonNegativeFloat | None = Field(
        None, description="Collision: every gripper box and finger capsule stays this far above the detected table, "
                          "plus table_uncertainty_m. None: the gripper spec's finger_table_clearance_m, the number "
                          "the arm refuses grasps below.")
    table_uncertainty_m: NonNegativeFloat = Field(
        0.002, description="Collision: how far the detected table plane may lie above the true one (added to the "
                           "clearance, so the arm's check on the true table passes).")
    occlusion_depth_m: NonNegativeFloat = Field(
        0.04, description="Collision: the unseen space this far behind each observed point, along its sensor ray, "
                          "counts as occupied (the hand must not reach into what the sensor could not see).")
    occlusion_samples: int = Field(4, ge=0, description="Collision: points sampled along each ray over that depth.")
    point_clearance_m: NonNegativeFloat = Field(
        0.002, description="Collision: gripper boxes grown by this against observed points.")
    approach_distance_m: NonNegativeFloat = Field(0.10, description="Collision: the straight approach along TCP z checked too.")

    # --- H. next view ---
    max_views: PositiveInt = Field(2, description="Paper: at most two point clouds; on the last view a failure is no_grasp.")
    main_plane_threshold_m: PositiveFloat = Field(0.004, description="Step H RANSAC: distance to the main plane of the object.")
    main_plane_max_tilt_rad: PositiveFloat = Field(
        0.8, description="Step H: the main plane's normal is within this of the XOZ plane, so it projects to a line.")
    main_plane_min_points: PositiveInt = Field(20, description="Step H: least inliers of the main plane.")
    next_view_near_distance_m: PositiveFloat = Field(
        0.45, description="Step H fallback: when the arm cannot reach the next view at the current distance R, the same "
                          "rotation with R this close to Oc (never under the sensor's minimum range).")
    next_view_min_height_m: NonNegativeFloat = Field(
        0.05, description="Step H: the next sensor position stays this far above the table (else the other way round).")

    # --- the multi-approach planner (``multi_approach``: steps C-G over a family of approaches) ---
    top_k: PositiveInt = Field(5, description="multi_approach: ranked grasps returned (best first).")
    approach_tilt_steps: int = Field(
        2, ge=0, description="multi_approach: approaches tilted between the line of sight and straight down "
                             "(evenly spaced), besides those two.")
    approach_level: bool = Field(
        True, description="multi_approach: also approach level with the table, along the line of sight's horizontal "
                          "part (a tall object's near side is then one radius in front of its contacts, not the "
                          "longer chord along a line of sight from above).")
    approach_top_slab_m: NonNegativeFloat = Field(
        0.04, description="multi_approach: last, straight down over only the object's top this deep (m; 0: none), "
                          "so a bottle's neck is scanned on its own instead of inside the body's outline.")
    approach_down_turns_rad: tuple[float, ...] = Field(
        (math.pi / 6, math.pi / 3), description="multi_approach: last, both straight-down approaches again with their "
        "in-plane axes turned about the table normal by each of these (rad; with the across twins the hand closes "
        "every 30 degrees): a random polygon's two most nearly parallel walls lie along neither principal axis "
        "(planner-only on the train split, 800 objects: 728 -> 737 sound, extrusions 86 -> 92 of 114, and 264 -> "
        "267 on 300 more; with each turn's hull drawn afresh: two turns 741, one of 45 degrees 736, three of 22.5 "
        "737, four of 18 738; the line of sight turned too: 740).")
    approach_side_tilt_rad: NonNegativeFloat = Field(
        0.0, description="multi_approach: straight down also tilted by this to either side across the view "
                         "(0: none).")
    approach_min_separation_rad: NonNegativeFloat = Field(
        0.15, description="multi_approach: an approach within this of one already in the family is dropped.")
    approach_hull_max_points: PositiveInt = Field(
        3000, description="multi_approach: raw object points (evenly strided) projected for each approach's hull.")
    approach_max_candidates: PositiveInt = Field(
        12, description="multi_approach: rectangles tried per approach and in-plane axis off the paper's "
                                   "frame, in order of delta (the paper's frame tries max_grasp_candidates).")
    approach_max_xoy_angle_rad: PositiveFloat = Field(
        0.35, description="multi_approach: off the paper's own frame, a rectangle whose fitted sides meet at more "
                          "than this (step F's delta) is rejected (the sides converge: the pads would slip).")
    narrow_object_min_width_m: PositiveFloat = Field(
        0.006, description="multi_approach, step F off the paper's frame: an object narrower along Y than the hand "
                           "is wide, but at least this wide (m), gets one rectangle over all its scan lines (the "
                           "pads overhang it at both ends) instead of none.")
    enough_sound_grasps: PositiveInt = Field(
        8, description="multi_approach: stop trying further approaches once this many sound grasps are found "
                       "(more than top_k: the score then picks among several approaches).")
    hidden_back_depth_m: NonNegativeFloat = Field(
        0.05, description="multi_approach hidden back: unseen space behind each observed point along its ray counts "
                          "as object up to this depth, never below the table.")
    hidden_back_margin_share: NonNegativeFloat = Field(
        0.05, description="multi_approach hidden back (symmetry): the back reaches at most this share of the object's "
                         "observed extent (across the table, away from the sensor) beyond its farthest observed point.")
    hidden_back_footprint_margin_m: NonNegativeFloat | None = Field(
        0.01, description="multi_approach hidden back (symmetry): bounded by the observed points' footprint on the "
                           "table (their vertical projection's convex hull) grown by this, besides the line across "
                           "the view: a box turned on the table, whose top is seen, ends at the top's far edge, not "
                           "at a line through its farthest corner; None: the line alone (train split: 0.005-0.02 "
                           "alike, 0.01 best).")
    hidden_back_turned_top_band_m: NonNegativeFloat | None = Field(
        0.02, description="multi_approach hidden back (symmetry): the footprint and the line across the view also "
                          "hold the observed points turned half a turn about the vertical through the observed top's "
                          "centre, the mean of the points within this of the highest (m): a ball's or a blob's far "
                          "side bulges as far as its near side; None: the observed points alone (planner-only on the "
                          "train split, 800 objects: 712 -> 728 sound, the hand into the object 14 -> 7, friction "
                          "58 -> 48; 0.01 719, 0.03 716).")
    hidden_back_top_trim_share: float | None = Field(
        0.03, ge=0.0, lt=0.5, description="multi_approach hidden back (symmetry): the observed top's centre, about "
                                          "which the observed points are turned, is the middle of the top band's "
                                          "extent along each table axis with this share of its points cut off each "
                                          "end; None: the band's mean, which leans toward the camera (planner-only "
                                          "train blocks, 1 500 random-camera and 1 200 survey episodes: mean 1 292 / "
                                          "1 098 sound, 0.03 1 308 / 1 093; on 900 / 600 of them 0 781 / 557, 0.06 "
                                          "779 / 555, 0.12 774 / 558).")
    hidden_back_top_unseen_margin_m: float | None = Field(
        0.0, description="multi_approach hidden back: with the sensor no higher above the table than the highest "
                         "observed point plus this (m), no top face is seen, so the observed points' extent along the "
                         "view and their footprint are the front's alone: the symmetry and footprint bounds are "
                         "dropped and the back is the occlusion shadow alone (a 66 mm deep box seen from 10 degrees "
                         "up: 15 -> 64 mm behind its front; None: never. Planner-only train blocks 790 / 558 of "
                         "900 / 600 with None, 0 and 0.02; physics from random survey views, the paper's objects at "
                         "bench seed 3 and procedural:train:200:3000, 103/120 and 180/200 with None and 0, no "
                         "episode changed).")
    hidden_back_support_gap_m: NonNegativeFloat | None = Field(
        0.01, description="multi_approach hidden back: when the hidden back ends more than this above the table "
                          "everywhere (nothing seen or modelled holds the object up), the collision check also keeps "
                          "the hand out of each observed point's shadow on down to the table (None: never; train "
                          "split, planner-only: 1 of 1 500 first grasps changed, a hand into a tall box seen from "
                          "82 degrees up; with the lowest observed point 20 mm up as the test instead, 4 changed, "
                          "that one's outcome alone).")
    hidden_back_support_max_depth_m: NonNegativeFloat = Field(
        0.3, description="multi_approach hidden back: the shadow down to the table ends this far behind its point.")
    hidden_back_samples: int = Field(5, ge=0, description="multi_approach hidden back: samples along each ray.")
    hand_shadow_min_samples: NonNegativeInt = Field(
        3, description="multi_approach hand in the shadow: a grasp is refused when this many samples of its open fingers "
                       "lie in the object's shadow, pixel by pixel (services/planner/shadow.py; 0: never checked).")
    hand_shadow_spacing_m: PositiveFloat = Field(
        0.005, description="multi_approach hand in the shadow: the open fingers' boxes are sampled this far apart (m).")
    hand_shadow_gap_px: NonNegativeInt = Field(
        2, description="multi_approach hand in the shadow: an object return within this many pixels of a sample's "
                       "pixel stands for one the sensor dropped there (grazing incidence returns one pixel in ten).")
    hand_shadow_footprint_margin_m: NonNegativeFloat | None = Field(
        0.0, description="multi_approach hand in the shadow: a sample counts only within this of the observed "
                         "footprint (the hidden back's symmetry bound, with its own hidden_back_footprint_margin_m).")
    hidden_back_bounded_depth_m: NonNegativeFloat = Field(
        0.2, description="multi_approach hand in the shadow: how deep the back may run behind the observed surface "
                         "where the symmetry bounds hold (a top seen says where it ends; else hidden_back_depth_m).")
    hidden_tip_band_m: NonNegativeFloat = Field(
        0.003, description="multi_approach lost tip: the observed object's top is cut into slabs this deep (m), each "
                           "one's width across the table fitted with a line in the depth below the top; where that "
                           "line narrows to nothing above the top is where a tip the sensor lost ends (a tip a few "
                           "pixels wide is all depth edge: a cone's apex); 0: none.")
    hidden_tip_bands: int = Field(6, ge=3, description="multi_approach lost tip: slabs the line is fitted to.")
    hidden_tip_top_outliers: NonNegativeInt = Field(
        2, description="multi_approach lost tip: the highest observed points set aside as depth noise above the top "
                       "before the slabs are cut.")
    hidden_tip_max_width_m: NonNegativeFloat = Field(
        0.012, description="multi_approach lost tip: the line's width at the observed top is at most this (m): a top "
                           "that ends wider (a ball's dome, a bottle's cap) is seen whole.")
    hidden_tip_narrowing: tuple[NonNegativeFloat, NonNegativeFloat] = Field(
        (0.2, 1.5), description="multi_approach lost tip: the line narrows by this much width per height (least, "
                                "most): a wall standing straight up, a rod's end, narrows by none; a dome's top, seen "
                                "whole, by more than a cone of 37 degrees half-angle (train split: the two superquadrics "
                                "whose seen tops got a column, at 2.4 and 2.5, all the cones at 0.3-0.8).")
    hidden_tip_edge_loss_m: NonNegativeFloat = Field(
        0.003, description="multi_approach lost tip: the width (m) the sensor's dropout at a thin part's two depth "
                           "edges takes off every seen width (an edge pixel or two each side at 0.4-0.9 m).")
    hidden_tip_max_height_m: NonNegativeFloat = Field(
        0.015, description="multi_approach lost tip: the extrapolated tip reaches at most this far above the highest "
                           "observed point (m).")
    hidden_back_max_points: PositiveInt = Field(
        800, description="multi_approach hidden back: object voxels (evenly strided) whose rays are sampled.")
    view_border_margin_px: PositiveInt = Field(
        2, description="multi_approach field of view: object pixels this near the image's border touch it.")
    view_border_min_pixels: int = Field(
        10, ge=0, description="multi_approach field of view: with this many object pixels at the image's border the "
                              "object runs on beyond it, and a grasp with an open finger beyond the border is refused "
                              "(0: never).")
    view_border_pad_px: NonNegativeFloat = Field(
        20.0, description="multi_approach field of view: beyond a side of the image, a finger this many pixels "
                          "along the side from where the object meets it counts as next to it.")
    near_range_band_m: NonNegativeFloat = Field(
        0.01, description="multi_approach field of view: object points this near the sensor's minimum range "
                          "(sensor_min_range_m) form its rim, where the object may go on nearer, unseen.")
    near_range_min_points: int = Field(
        10, ge=0, description="multi_approach field of view: with this many object points on the near range's rim a "
                              "grasp with the open hand nearer than the range next to the rim is refused (0: never).")
    near_range_pad_m: PositiveFloat = Field(
        0.03, description="multi_approach field of view: a hand part nearer than the minimum range counts as next to "
                          "the rim within this (m, across the rays, at the range).")
    near_range_top_face_share: PositiveFloat = Field(
        0.5, description="multi_approach field of view: a rim whose surface normals face up (near_range_top_face_min_cos) "
                         "this often lies on a top face, which goes on level beyond the range: no grasp is refused for "
                         "it (above 1: never so).")
    near_range_top_face_min_cos: float = Field(
        0.9, ge=0.0, le=1.0, description="multi_approach field of view: a rim normal within acos(this) of up faces up.")
    near_range_max_normals: PositiveInt = Field(
        200, description="multi_approach field of view: rim points (evenly strided) whose surface normals are fitted.")
    near_range_hole_min_share: NonNegativeFloat = Field(
        0.01, description="multi_approach field of view: with no object found, a hole of this share of the pixels "
                          "expected on the table returning nothing is something nearer than the minimum range, and "
                          "the plan asks for the same view near_range_back_off_m farther back (0: never).")
    near_range_hole_min_incidence_cos: float = Field(
        0.5, ge=0.0, le=1.0, description="multi_approach field of view: the table counts as expected in a pixel whose "
                                         "ray meets it within acos(this) of its normal (more grazing returns drop out).")
    near_range_hole_max_pixels: PositiveInt = Field(
        4_000_000, description="multi_approach field of view: an unorganised cloud is put back on its image for the "
                               "hole (near_range_hole_*) when that image has at most this many pixels.")
    near_range_hole_grid_tolerance_px: float = Field(
        0.1, gt=0.0, lt=0.5, description="multi_approach field of view: an unorganised cloud's ray lies on its "
                                         "sensor's grid when within this of a whole pixel from the least ray.")
    near_range_hole_grid_min_share: float = Field(
        0.95, gt=0.0, le=1.0, description="multi_approach field of view: an unorganised cloud is put back on its "
                                          "image only when this share of its rays lie on the grid.")
    closer_view_distance_m: NonNegativeFloat = Field(
        0.5, description="multi_approach step A: with the table found and no object on it, seen from farther than "
                         "this along the optical axis, the plan asks for the same view moved in to this distance from "
                         "the table (m): a small object lower than the table's noise band, 3 sigma of the depth "
                         "noise (16 mm at 0.95 m, 4.5 mm at 0.5 m), stands out of it closer; 0: never.")
    near_range_back_off_m: NonNegativeFloat = Field(
        0.2, description="Next views (multi_approach): when the object ran nearer than the sensor's minimum range, the "
                         "first candidate looks at Oc from the same side this much farther away; when it is wholly "
                         "nearer (a no-return hole, near_range_hole_*), the same view this much farther back (0: none).")
    normal_neighbours: int = Field(
        16, ge=4, description="Antipodality: voxels in each surface-normal fit (PCA); 16 voxels of 3 mm are a patch "
                              "of about 1 cm. A ray-cast ball's normals come out about 7 degrees off at the median "
                              "with 16, 13 with 8 (tests/planner/test_surface_normals.py).")
    contact_outer_share: float = Field(
        0.3, gt=0, le=1, description="Antipodality: the outermost share of a side's boundary points is its contact.")
    paper_frame_max_friction_mu: PositiveFloat = Field(
        0.7, description="Antipodality in the paper's own frame, whose steps F and G already balance the sides: "
                         "only a grasp needing more than this (estimated) is rejected (tuned on the procedural "
                         "train split: 0.6-0.8 alike, 1.0 and 0.5 worse).")
    contact_band_m: PositiveFloat = Field(
        0.002, description="Antipodality on the contour: what a closing pad meets within this much further travel "
                           "after its first touch is its contact patch (the pad's compliance, m).")
    contact_rays: int = Field(9, ge=2, description="Antipodality on the contour: rays cast across each pad's width.")
    contact_yaw_offsets_rad: tuple[float, ...] = Field(
        (-0.18, -0.09, 0.09, 0.18), description="Antipodality on the contour: turns of the hand about its approach "
                                                "tried when the pads need friction (rad); () keeps step F's direction.")
    contact_yaw_min_gain: NonNegativeFloat = Field(
        0.1, description="Antipodality on the contour: a turn is taken when it lowers the friction needed by this much.")
    contact_max_points: PositiveInt = Field(
        8, description="Antipodality: at most this many contact points (evenly strided) per side get a normal fit.")
    contact_normal_min_cos: float = Field(
        0.5, ge=0, le=1, description="Antipodality: a contact point's normal counts when within acos(this) of the "
                                     "finger's outward direction (points on faces turned to the camera do not).")
    friction_normals_weight: NonNegativeFloat = Field(
        0.6, description="Antipodality: the friction a grasp needs is the larger of this times the cloud normals' "
                         "estimate and the pads' contacts on the seen contour (0: the contour's alone), plus "
                         "friction_patch_weight's term. Near a "
                         "silhouette seen at a grazing angle the normals turn toward the camera (tuned on the "
                         "procedural train split and the paper's objects at bench seed 3: 1.0 refused most side "
                         "grasps of bottles; 0.6 and 0 alike, 0.6 keeps more lifts sound).")
    friction_patch_weight: NonNegativeFloat = Field(
        1.0, description="Antipodality: this times the pads' patch estimate on the modelled object (seen voxels and "
                         "hidden back; the tilt of the surface under each pad, along the approach too) is added to "
                         "the friction a grasp needs (0: off). Procedural train split, 1000 first plans sound with "
                         "random cameras / the survey view: 0 863/909, 1.0 875/924, 1.5 882/918; first view 801/882, "
                         "788/880, 764/837. A plane fitted to every point under the pad (not its height map) gave "
                         "885/919 but refused a box's top taken 11 mm below its rim; the tilt along the approach "
                         "alone 870/916; the larger of it and the other estimates instead of the sum gained nothing.")
    contact_patch_depth_m: PositiveFloat = Field(
        0.008, description="Antipodality on the modelled object: what lies within this of a pad's first touch along "
                           "the closing is its contact patch (m; train split, random cameras: 4 mm 868, 8 mm 875, "
                           "12 mm 879 of 1000, first view 796, 788, 778).")
    contact_patch_margin_m: NonNegativeFloat = Field(
        0.005, description="Antipodality on the modelled object: the pad's face grown by this on each edge bounds its "
                           "contact patch (m).")
    contact_patch_min_points: int = Field(
        6, ge=3, description="Antipodality on the modelled object: a pad with fewer points under it, or fewer "
                             "cells of its height map (voxel_size_m) holding one, has no patch estimate.")
    contact_within_pad_length: bool = Field(
        True, description="Antipodality from the cloud's normals: a side's contact points are its boundary points "
                          "within the pads' length along the approach (false: at every depth step G saw; procedural "
                          "train split 266 -> 268 of 300 sound, none lost; the paper's objects at seed 7 alike).")
    max_friction_mu: PositiveFloat = Field(
        0.45, description="Antipodality: a grasp whose contacts need more friction than this (estimated from the "
                         "cloud's normals, the seen contour and the slope under the pads) is rejected.")
    arm_obstacle_support_m: NonNegativeFloat = Field(
        0.02, description="A plan's obstacles for the arm's moves: the object and the clusters whose lowest voxel is "
                          "within this of the table (what stands on it; a cluster floating above it is the arm "
                          "itself, seen by its own camera).")
    arm_obstacle_voxel_m: PositiveFloat = Field(
        0.01, description="A plan's obstacles for the arm's moves (the voxels step A found above the table, world "
                          "frame): one voxel per cube of this side (the arm's bodies are capsules 2-7.5 cm thick).")
    arm_obstacle_max_points: NonNegativeInt = Field(
        2048, le=8192, description="A plan's obstacles for the arm's moves: at most this many, evenly strided "
                                   "(0: none sent; 8192 is the messages' cap, MAX_OBSTACLE_POINTS, not imported "
                                   "here so that `grasp plan` loads no message code).")
    min_points_between_pads: NonNegativeInt = Field(
        5, description="multi_approach: a grasp with fewer object voxels (seen or modelled back) where the pads "
                       "close is rejected: it would close on nothing.")
    max_com_offset_m: PositiveFloat = Field(
        0.03, description="A grasp whose closing line passes farther than this, across the table, from the centre-of-"
                          "mass estimate is rejected (the object would turn in the hand: a mug by its handle).")
    score_delta_scale_rad: PositiveFloat = Field(0.1, description="Score: XOY delta counted in units of this.")
    score_mu_scale: PositiveFloat = Field(
        0.2, description="Score: needed friction counted in units of this (train split: 0.15-0.3 alike, 0.4 worse).")
    score_clearance_m: PositiveFloat = Field(
        0.02, description="Score: table clearance of the fingertips below this costs (linearly, up to 1).")
    score_com_scale_m: PositiveFloat = Field(
        0.03, description="Score: distance from the closing line to the centre-of-mass estimate in units of this.")
    score_approach_cost: NonNegativeFloat = Field(
        3.0, description="Score: cost of an approach other than the line of sight per radian away from it "
                          "(the arm reaches along the view more easily).")
    score_closing_tilt_cost: NonNegativeFloat = Field(
        10.0, description="Score: cost per radian of the closing axis out of the table plane (pads squeezing "
                          "up or down a wall meet its top edge first; train split: 8-30 alike, 3 less).")
    max_level_closing_tilt_rad: NonNegativeFloat = Field(
        0.07, description="Ranking: a sound grasp whose closing axis leaves the table plane by more than this "
                          "(rad) counts as tilted: ranked after every level one, and not toward "
                          "enough_sound_grasps. Flat pads closing up or down a wall a few degrees off its normal "
                          "rest on it at opposite ends, so the contact line runs off the closing axis (planner-only "
                          "on the train split, 600 objects: 520 -> 530 sound; 0.035 alike, 0.105 526).")
    grasp_min_separation_m: PositiveFloat = Field(
        0.006, description="Ranking: a grasp whose TCP is this close to a better one with a similar axis is a duplicate.")
    grasp_min_separation_rad: PositiveFloat = Field(
        0.3, description="Ranking: closing axes or approaches differing by more than this make grasps distinct.")

    # --- ranked next views (multi_approach) ---
    view_rotations_rad: list[float] = Field(
        [0.8, -0.8, 1.6, -1.6, 2.4, -2.4], description="Next views: rotations about the table normal through Oc "
                                                        "tried after the paper's step H views.")
    view_elevations_rad: list[float] = Field(
        [0.6, 1.0], description="Next views: elevations above the table of those candidate views.")
    view_recentre_back_off_m: NonNegativeFloat = Field(
        0.10, description="Next views (multi_approach): when the object ran out of the image, the first candidate "
                          "looks at Oc from the same side this much farther away (0: none).")
    view_max_candidates: PositiveInt = Field(12, description="Next views: ranked candidates returned.")

    @model_validator(mode="after")
    def _fill_from_gripper(self) -> "PlannerParams":
        if self.grasp_range_m is None:
            object.__setattr__(self, "grasp_range_m", self.gripper.max_opening_m)
        if self.hand_width_m is None:
            object.__setattr__(self, "hand_width_m", self.gripper.pad_width_m)
        if self.table_clearance_m is None:
            object.__setattr__(self, "table_clearance_m", self.gripper.finger_table_clearance_m)
        if self.sensor_max_range_m <= self.sensor_min_range_m:
            raise ValueError("sensor_max_range_m must exceed sensor_min_range_m")
        return self

    @classmethod
    def from_gripper(cls, spec: GripperSpec, **overrides: Any) -> "PlannerParams":
        """Parameters for ``spec``: grasping range = max opening, hand width = pad width."""
        return cls(gripper=spec, **overrides)

    @property
    def table_gap_m(self) -> float:
        """What every part of the hand keeps above the detected table: the clearance and the plane's uncertainty."""
        return float(self.table_clearance_m) + self.table_uncertainty_m

    @property
    def max_graspable_width_m(self) -> float:
        """Step E's test: widest scan line the open pads can still pass (range less the minimum clearance)."""
        return float(self.grasp_range_m) - 2.0 * self.min_finger_clearance_m

    @property
    def max_opening_m(self) -> float:
        """The widest the fingers may open: the range, and never more than the gripper can."""
        return min(float(self.grasp_range_m), self.gripper.max_opening_m)


PLANNER_TOML = CONFIG_DIR / "planner.toml"


def load_planner_params(path: str | Path | None = None, overrides: list[str] | dict[str, Any] | None = None
                        ) -> PlannerParams:
    """The one loader of planner parameters (service, ``grasp plan``, benches): the model's defaults,
    then ``path`` (default ``config/planner.toml`` when present), then ``overrides``; the gripper
    geometry always comes from ``config/gripper_spec.toml``. The same cloud then gives the same
    plan offline and through the service."""
    if path is None and PLANNER_TOML.exists():
        path = PLANNER_TOML
    return load_params(PlannerParams, path, overrides)

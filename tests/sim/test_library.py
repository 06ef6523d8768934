"""Every library object: reset into the scene, seen by the depth camera, lifted by a hand-placed grasp."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.common.geometry import invert_transform
from zgrasp.services.sim.objects import object_names
from zgrasp.services.sim.scripted import scripted_grasp


@pytest.mark.parametrize("name", object_names())
def test_reset_render_lift(world, view, name):
    info = world.reset(name, seed=11)
    T_obj = np.asarray(info.T_world_object)
    view(world, tuple(T_obj[:2, 3] + [-0.1, 0.0]), 0.64)
    frame = world.capture()
    # the object shows up: returns over its footprint well above the table (a cup shows its rim and inside)
    T_sw = invert_transform(world.sensor_pose())
    top = T_sw @ np.array([*T_obj[:2, 3], world.object_spec.height_m * 0.9, 1.0])
    u = int(round(frame.fx * top[0] / top[2] + frame.cx))
    v = int(round(frame.fy * top[1] / top[2] + frame.cy))
    patch = frame.depth[max(v - 25, 0):v + 26, max(u - 25, 0):u + 26]
    table_depth = world.sensor_pose()[2, 3]
    assert np.isfinite(patch).mean() > 0.3
    assert np.nanmin(patch) < table_depth - 0.05
    out = scripted_grasp(world)
    assert out.verdict.held, f"{name}: {out.verdict.reason}"

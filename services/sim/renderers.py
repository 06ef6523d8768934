"""The wrist camera's depth renderers, side by side behind one method, chosen by ``depth_renderer``.

A renderer is built as ``Renderer(scene, camera, params)`` from the SAPIEN scene, the camera
component on the camera link (its entity's pose is the optical frame) and :class:`SimParams`,
and answers :meth:`DepthRenderer.depth_true`: noise-free optical-frame depth (float64 metres, NaN
where nothing is drawn, no range filter). The noise model and frame numbering are the camera's
(``camera.py``), the same for every renderer. Modules are imported only when chosen.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import sapien

from zgrasp.common.backends import BackendRegistry
from zgrasp.services.sim import depth as depthlib
from zgrasp.services.sim.params import SimParams

DEPTH_RENDERERS = BackendRegistry("sim depth renderer", {
    "raycast": "zgrasp.services.sim.raycast_depth:RaycastDepthRenderer",
    "sapien": "zgrasp.services.sim.renderers:SapienDepthRenderer",
})


class DepthRenderer(Protocol):
    def depth_true(self) -> np.ndarray: ...


def take_picture(scene: sapien.Scene, camera: sapien.render.RenderCameraComponent, kind: str) -> np.ndarray:
    """One SAPIEN picture of ``kind`` (``GbufferDepth``, ``Color``) with the poses of now."""
    scene.update_render()
    camera.take_picture()
    return camera.get_picture(kind)


class SapienDepthRenderer:
    """SAPIEN's camera: the depth buffer of a rasterised picture (Vulkan; lavapipe on a CPU machine)."""

    def __init__(self, scene: sapien.Scene, camera: sapien.render.RenderCameraComponent, params: SimParams):
        self._scene, self._camera, self._params = scene, camera, params

    def depth_true(self) -> np.ndarray:
        buf = take_picture(self._scene, self._camera, "GbufferDepth")
        return depthlib.linearize(buf, self._params.render_near_m, self._params.render_far_m)


def make_depth_renderer(scene: sapien.Scene, camera: sapien.render.RenderCameraComponent,
                        params: SimParams) -> DepthRenderer:
    """The renderer ``params.depth_renderer`` names."""
    return DEPTH_RENDERERS.factory(params.depth_renderer)(scene, camera, params)

"""The wrist depth camera: pictures from the chosen depth renderer, the sensor's noise model and frame numbering."""

from __future__ import annotations

import numpy as np
import sapien

from zgrasp.common.messages import DepthFrame
from zgrasp.services.sim import depth as depthlib
from zgrasp.services.sim.errors import SimError
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.renderers import make_depth_renderer, take_picture


class WristCamera:
    """Pictures from ``component`` (None in a world made without rendering, which refuses them).

    Depth comes from the renderer ``params.depth_renderer`` names (``renderers.py``); colour
    always from SAPIEN's camera.
    """

    def __init__(self, scene: sapien.Scene, component: sapien.render.RenderCameraComponent | None, p: SimParams):
        self._scene = scene
        self.component = component
        self._params = p
        self._renderer = make_depth_renderer(scene, component, p) if component is not None else None
        self._frame_seq = 0  # frames since the world was made (DepthFrame.seq)
        self._frame_seq_scene = 0  # frames since the last reset (seeds the noise with the scene seed)
        self._scene_seed = 0

    def start_scene(self, seed: int) -> None:
        """A reset: the noise of the following frames is seeded by ``seed`` and the frame count in this scene."""
        self._scene_seed = seed
        self._frame_seq_scene = 0

    def _check_rendering(self) -> None:
        if self.component is None:
            raise SimError("this world was made without rendering")

    def render_depth_true(self) -> np.ndarray:
        """Noise-free optical-frame depth (float64, NaN where nothing was drawn), no range filter."""
        self._check_rendering()
        return self._renderer.depth_true()

    def render_color(self) -> np.ndarray:
        """RGB uint8 (H, W, 3) (for logging and debugging)."""
        self._check_rendering()
        rgba = take_picture(self._scene, self.component, "Color")
        return (np.clip(rgba[..., :3], 0, 1) * 255).astype(np.uint8)

    def capture(self, stamp: float) -> DepthFrame:
        """One sensor frame: rendered depth with the noise model, NaN outside the sensor range."""
        p = self._params
        z = self.render_depth_true()
        rng = np.random.default_rng([p.depth_seed % (1 << 63), abs(self._scene_seed), self._frame_seq_scene])
        depth = depthlib.apply_noise(z, p, rng)
        fx, fy, cx, cy = depthlib.intrinsics(p)
        frame = DepthFrame(depth=depth, fx=fx, fy=fy, cx=cx, cy=cy, stamp=stamp, seq=self._frame_seq)
        self._frame_seq += 1
        self._frame_seq_scene += 1
        return frame

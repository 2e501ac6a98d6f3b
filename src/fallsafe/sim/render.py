"""Offscreen frames of a MuJoCo task, for `render_mode='rgb_array'`.

On a machine without a display, MuJoCo renders through EGL (`fallsafe` sets
`MUJOCO_GL=egl` when neither `MUJOCO_GL` nor `DISPLAY` is set; Debian's `libegl1`
provides it).
"""

from __future__ import annotations

import mujoco
import numpy as np

from fallsafe.errors import FallsafeError


class RgbArrayRendering:
    """`render()` returns an RGB frame (480 x 640) of the task's `model` and `data`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    render_mode: str | None = None
    _renderer: mujoco.Renderer | None = None

    def _check_render_mode(self, render_mode: str | None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise FallsafeError(f"render_mode '{render_mode}': expected 'rgb_array' or None")
        self.render_mode = render_mode

    def render(self) -> np.ndarray:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 480, 640)
        self._renderer.update_scene(self.data)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

"""fallsafe: learning and evaluating control policies for fall prevention and safe falling."""

import os

# Render offscreen through EGL on a machine without a display (before MuJoCo loads GL).
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

import fallsafe.tasks  # noqa: E402, F401  registers the fallsafe/... gymnasium ids

__version__ = "0.1.0"

import os

# As fallsafe does on import: offscreen rendering through EGL without a display. Set here
# too because this file imports mujoco first, and MuJoCo picks its GL backend on import.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

import mujoco  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def floating_box() -> mujoco.MjModel:
    """A 2 kg box floating free, no gravity, no floor."""
    spec = mujoco.MjSpec()
    spec.option.gravity = [0, 0, 0]
    body = spec.worldbody.add_body(name="box", pos=[0, 0, 1])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1], mass=2.0)
    return spec.compile()


@pytest.fixture
def standing_coman():
    """ComanStand-v0 after 0.5 s under its standing PD controller, and the controller."""
    import gymnasium as gym

    from fallsafe.evaluate.region import default_controller

    env = gym.make("fallsafe/ComanStand-v0", init_noise=0.0).unwrapped
    obs, _ = env.reset(seed=0)
    controller = default_controller(env)
    for _ in range(50):
        obs, *_ = env.step(controller.act(obs))
    return env, controller

import mujoco
import numpy as np
import pytest

from fallsafe.sim import ContactMonitor


def _ball(mass=1.0, height=0.5):
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    ball = spec.worldbody.add_body(name="ball", pos=[0, 0, height])
    ball.add_freejoint()
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], mass=mass)
    return spec.compile()


def test_impulse_of_a_landing_ball_balances_its_momentum():
    model = _ball()
    data = mujoco.MjData(model)
    monitor = ContactMonitor(model, accel_body="ball")
    for _ in range(1000):  # 2 s: falls, lands, rests
        mujoco.mj_step(model, data)
        monitor.update(data)
    event = monitor.events[0]
    assert event.body == "ball" and event.end is None
    # Over the contact, the floor removes the landing momentum and then carries the weight.
    v_land = np.sqrt(2 * 9.81 * (0.5 - 0.05))
    resting = data.time - event.start
    expected = 1.0 * v_land + 1.0 * 9.81 * resting
    assert event.impulse == pytest.approx(expected, rel=0.05)
    assert event.peak_force > 9.81 * 5  # the landing spike is well above the weight
    assert monitor.peak_acceleration > 50.0
    assert monitor.impulse_by_body()["ball"] == event.impulse


def test_heavier_ball_lands_harder():
    impulses = []
    for mass in (1.0, 3.0):
        model = _ball(mass)
        data = mujoco.MjData(model)
        monitor = ContactMonitor(model)
        for _ in range(200):
            mujoco.mj_step(model, data)
            monitor.update(data)
        impulses.append(monitor.max_impulse())
    assert impulses[1] > 2.5 * impulses[0]

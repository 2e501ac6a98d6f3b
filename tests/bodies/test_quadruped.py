import mujoco
import numpy as np
import pytest

from fallsafe.bodies import quadruped
from fallsafe.errors import FallsafeError


def _standing(model, seconds=2.0):
    data = mujoco.MjData(model)
    qadr = [model.joint(n).qposadr[0] for n in quadruped.joint_names()]
    data.qpos[2] = 0.283
    data.qpos[qadr] = quadruped.stand_pose()
    data.ctrl[:] = quadruped.stand_pose()
    mujoco.mj_step(model, data, int(seconds / model.opt.timestep))
    return data


def test_the_quadruped_has_the_a1_figures_and_stands_on_four_feet():
    model = quadruped.build()
    assert model.body_subtreemass[1] == pytest.approx(12.453, abs=1e-3)
    assert model.nu == 12 and model.opt.timestep == pytest.approx(0.002)
    assert (model.actuator_forcerange[:, 1] == quadruped.TORQUE_LIMIT).all()
    data = _standing(model)
    feet = {model.geom(f"{leg}_foot").id for leg in quadruped.LEGS}
    touching = {int(c.geom1) for c in data.contact[: data.ncon]} | {
        int(c.geom2) for c in data.contact[: data.ncon]
    }
    assert feet <= touching
    assert 0.25 < data.qpos[2] < 0.30
    assert abs(data.qpos[0]) < 0.05  # it stands where it was put


def test_parameters_set_the_ground_masses_and_servos():
    nominal = quadruped.build()
    model = quadruped.build()
    values = {
        "contact_stiffness": 20000.0,
        "contact_damping": 300.0,
        "torso_mass": 6.0,
        "kp": 80.0,
        "friction": 0.5,
    }
    quadruped.apply(model, nominal, values)
    floor = model.geom("floor").id
    np.testing.assert_allclose(model.geom_solref[floor], [-20000.0, -300.0])
    assert model.geom_friction[floor, 0] == 0.5
    assert model.body("torso").mass[0] == pytest.approx(6.0)
    assert (model.actuator_gainprm[:, 0] == 80.0).all()
    # A softer ground lets the robot sink deeper.
    soft = quadruped.build()
    quadruped.apply(soft, nominal, {"contact_stiffness": 300.0})
    assert _standing(soft).qpos[2] < _standing(model).qpos[2] - 0.005
    with pytest.raises(FallsafeError, match="torso_mass"):
        quadruped.apply(model, nominal, {"torso_mass": 1000.0})


def test_suspended_the_torso_is_fixed_in_the_air():
    model = quadruped.build(suspended=True)
    assert model.nq == 12
    data = _standing(model, 1.0)
    assert data.ncon == 0


def test_the_aliengo_has_its_figures_and_its_knee_gain_sets_only_the_knees():
    nominal = quadruped.build(figures=quadruped.ALIENGO)
    assert nominal.body_subtreemass[1] == pytest.approx(20.637, abs=1e-3)
    assert (nominal.actuator_forcerange[:, 1] == 44.4).all()
    params = quadruped.ALIENGO_PARAMETERS
    assert sum(p.observable for p in params) == 17 and len(params) == 27
    model = quadruped.build(figures=quadruped.ALIENGO)
    quadruped.apply(model, nominal, {"kp_knee": 200.0, "RL_thigh_mass": 0.7}, params)
    knees = [model.actuator(f"{leg}_knee_servo").id for leg in quadruped.LEGS]
    others = [i for i in range(model.nu) if i not in knees]
    assert (model.actuator_gainprm[knees, 0] == 200.0).all()
    assert (model.actuator_biasprm[knees, 1] == -200.0).all()
    assert (model.actuator_gainprm[others, 0] == quadruped.ALIENGO.kp).all()
    assert model.body("RL_thigh").mass[0] == pytest.approx(0.7)
    assert model.body("FR_thigh").mass[0] == pytest.approx(0.639)
    quadruped.apply(model, nominal, {"torque_limit": 40.0}, params)
    assert (model.actuator_forcerange[:, 1] == 40.0).all()  # the servos' own limit

import mujoco
import numpy as np
import pytest

from fallsafe.bodies import coman


def test_figures_of_the_coman_urdf():
    model = coman.build()
    hinges = [
        model.joint(i).name
        for i in range(model.njnt)
        if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    assert len(hinges) == 23 and set(hinges) == set(coman.JOINTS)
    assert model.nv == 29  # 23 joints + 6-DoF floating base
    assert 28.0 < model.body_subtreemass[0] < 31.0
    assert model.opt.timestep == 0.002
    np.testing.assert_allclose(model.jnt_actfrcrange[1:], [[-35.0, 35.0]] * 23)
    servo = model.actuator("right_knee_servo").id
    assert model.actuator_gainprm[servo, 0] == 100.0 and model.actuator_biasprm[servo, 2] == -1.0


def test_height_and_stance():
    model = coman.build()
    data = mujoco.MjData(model)
    data.qpos[:] = coman.stand_qpos(model)
    mujoco.mj_forward(model, data)
    head_top = data.geom_xpos[model.geom("head").id][2] + model.geom_size[model.geom("head").id][0]
    assert head_top == pytest.approx(0.95, abs=0.06)
    soles = [data.site_xpos[model.site(s).id][2] for s in ("left_foot_toe", "right_foot_heel")]
    np.testing.assert_allclose(soles, 0.0, atol=2e-3)


def test_length_scale_scales_the_body():
    tall = coman.build(coman.ComanOptions(length_scale=1.2))
    data = mujoco.MjData(tall)
    data.qpos[:] = coman.stand_qpos(tall)
    mujoco.mj_forward(tall, data)
    assert data.xpos[tall.body("pelvis").id][2] == pytest.approx(
        1.2 * coman.build().body("pelvis").pos[2], rel=0.01
    )

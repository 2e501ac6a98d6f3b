from fallsafe.control import ZeroController
from fallsafe.evaluate import gait
from fallsafe.evaluate.region import make_controller
from fallsafe.policies import shipped
from fallsafe.tasks.human_walk import HumanWalk


def test_shipped_walking_policy_walks_where_tracking_the_reference_alone_falls():
    folder = str(shipped("walking/human"))
    options = gait.observation_options(folder)  # the person and observation it was trained on
    env = HumanWalk(push_max=0.0, random_phase=False, init_noise=0.0, **options)
    policy = make_controller(folder, env)
    walked = gait.walk(env, policy, seconds=5.0)
    assert walked.fall_time is None
    assert walked.com[-1, 0] - walked.com[0, 0] > 2.0  # forward, at over 0.4 m/s
    assert len(walked.heel_strikes(0)) >= 3
    tracking = gait.walk(env, ZeroController(env.action_space.shape[0]), seconds=5.0)
    assert tracking.fall_time is not None and tracking.fall_time < 5.0

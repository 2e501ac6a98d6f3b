import numpy as np

from fallsafe.methods.falling.abstract import AbstractFallModel
from fallsafe.methods.falling.config import PlannerGrid
from fallsafe.methods.falling.diagnose import diagnose
from fallsafe.methods.falling.mixture import MixtureOfActorCritics
from fallsafe.methods.falling.train import new_mixture
from fallsafe.policies import shipped


def test_the_trained_policy_loses_less_to_the_planner_than_an_untrained_one():
    grid = PlannerGrid(theta2_points=9, r2_points=2, dr_points=1, state_points=11)  # quick
    trained = diagnose(MixtureOfActorCritics.load(shipped("falling/mixture")), 8, grid=grid)
    untrained = diagnose(new_mixture(AbstractFallModel()), 8, grid=grid)
    loss = {
        name: d["choice_loss_total"] + d["action_loss_total"]
        for name, d in (("trained", trained), ("untrained", untrained))
    }
    assert loss["trained"] < loss["untrained"]
    for d in (trained, untrained):
        first = d["stages"][0]
        assert first["stage"] == 0 and first["decisions"] == 8
        # The planner's best contact is the best by its own values: no choice gains on it.
        assert all(s["choice_loss_mean"] >= 0.0 for s in d["stages"])
        assert np.isclose(
            sum(s["choice_loss_mean"] * s["decisions"] for s in d["stages"]) / 8,
            d["choice_loss_total"],
        )

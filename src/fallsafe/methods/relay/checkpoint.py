"""The node a relay run is training, saved after each of its rounds, so that a killed run
resumes inside the node (a node trains up to node_rounds x steps_per_node steps: 600k
by default, 20 minutes of a hopper run)."""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from fallsafe.errors import FallsafeError
from fallsafe.files import write_json
from fallsafe.learn.reward_scale import restore_return_statistics
from fallsafe.tasks.relay import Gaussian

FOLDER = "node_in_training"


@dataclass
class NodeInTraining:
    node: int  # its index in the graph once added
    start: Gaussian  # the start it trains from (a resumed run keeps it)
    trained: int  # PPO steps so far
    rounds: int  # rounds done
    finished: bool  # solved its start: no more rounds
    samples: int  # the run's samples, with this node's checks so far
    wall_time_s: float  # the run's
    return_rms: dict[str, Any]  # the reward normaliser's running return statistics
    retries: int = 0  # times its start moved back toward its parent's
    success_rate: float | None = None  # its last check from its start

    def save(self, out: Path, model: PPO) -> None:
        folder = out / FOLDER
        folder.mkdir(parents=True, exist_ok=True)
        model.save(folder / "model.zip")
        write_json(folder / "state.json", asdict(self) | {"start": self.start.to_json()})

    @classmethod
    def load(cls, out: Path, node: int) -> NodeInTraining | None:
        """Node `node` as a killed run left it in `out`; None if that node was not in
        training there."""
        path = out / FOLDER / "state.json"
        if not path.is_file():
            return None
        try:
            state = json.loads(path.read_text())
            state["start"] = Gaussian.from_json(state["start"])
            saved = cls(**state)
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            raise FallsafeError(f"'{path}' is corrupt ({err}): delete its folder") from None
        return saved if saved.node == node else None

    def policy(self, out: Path, env: VecNormalize) -> PPO:
        """The saved policy on `env`, whose return normaliser goes back to where it was."""
        model = PPO.load(out / FOLDER / "model.zip", env=env, device="cpu")
        restore_return_statistics(env, self.return_rms)
        return model

    @staticmethod
    def clear(out: Path) -> None:
        shutil.rmtree(out / FOLDER, ignore_errors=True)

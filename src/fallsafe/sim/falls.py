"""Fall criteria: one named test per task of whether the agent has fallen."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from fallsafe.errors import FallsafeError

CRITERION_HELP = (
    "tilt:DEG (the body given by the task tilts beyond DEG degrees from upright), "
    "tilt:BODY:DEG, height:BODY:M (the body's origin below M metres; BODY may be 'com'), "
    "contact:BODY (BODY touches the floor; 'contact:nonfoot' for any body but the feet)"
)


@dataclass(frozen=True)
class FallCriterion:
    """`kind` is tilt, height or contact; `body` names the body it watches."""

    kind: Literal["tilt", "height", "contact"]
    body: str
    threshold: float = 0.0  # radians for tilt, metres for height

    def __str__(self) -> str:
        if self.kind == "tilt":
            return f"tilt:{self.body}:{np.degrees(self.threshold):g}"
        if self.kind == "height":
            return f"height:{self.body}:{self.threshold:g}"
        return f"contact:{self.body}"

    def bind(self, model: mujoco.MjModel, feet: tuple[str, ...] = ()) -> BoundFallCriterion:
        return BoundFallCriterion(self, model, feet)


class BoundFallCriterion:
    """A criterion resolved against one model: ids looked up once, cheap to test each step."""

    def __init__(self, criterion: FallCriterion, model: mujoco.MjModel, feet: tuple[str, ...]):
        self.criterion = criterion
        self.body_id = -1
        self.floor_geoms: set[int] = set()
        self.watched: np.ndarray = np.zeros(model.nbody, dtype=bool)
        body = criterion.body
        if body == "com" and criterion.kind != "height":
            raise FallsafeError(f"fall criterion '{criterion}': 'com' only goes with height")
        if body not in ("com", "nonfoot"):
            self.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
            if self.body_id < 0:
                names = [model.body(i).name for i in range(1, model.nbody)]
                raise FallsafeError(
                    f"fall criterion '{criterion}': body '{body}' is not in the model; "
                    f"bodies: {names}"
                )
        if criterion.kind == "contact":
            self.floor_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == 0}
            if body == "nonfoot":
                foot_ids = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f) for f in feet}
                self.watched[1:] = True
                for f in foot_ids:
                    if f >= 0:
                        self.watched[f] = False
            else:
                self.watched[self.body_id] = True
        elif body == "nonfoot":
            raise FallsafeError(f"fall criterion '{criterion}': 'nonfoot' only goes with contact")

    def fallen(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        c = self.criterion
        if c.kind == "height":
            z = data.subtree_com[0][2] if c.body == "com" else data.xpos[self.body_id][2]
            return bool(z < c.threshold)
        if c.kind == "tilt":
            # The body's z axis against the world's: cos(tilt) = R[2, 2].
            return bool(data.xmat[self.body_id][8] < np.cos(c.threshold))
        for i in range(data.ncon):
            con = data.contact[i]
            g1, g2 = con.geom1, con.geom2
            if g1 in self.floor_geoms and self.watched[model.geom_bodyid[g2]]:
                return True
            if g2 in self.floor_geoms and self.watched[model.geom_bodyid[g1]]:
                return True
        return False


def parse_fall_criterion(text: str, default_body: str | None = None) -> FallCriterion:
    """Read the short form, e.g. `tilt:45`, `height:pelvis:0.6`, `contact:head`."""
    parts = text.strip().split(":")
    kind = parts[0]
    try:
        if kind == "tilt" and len(parts) in (2, 3):
            body = parts[1] if len(parts) == 3 else default_body
            if body is None:
                raise FallsafeError(f"fall criterion '{text}': name the body, e.g. tilt:torso:45")
            degrees = float(parts[-1])
            if not 0 < degrees < 180:
                raise FallsafeError(f"fall criterion '{text}': tilt must be in (0, 180) degrees")
            return FallCriterion("tilt", body, float(np.radians(degrees)))
        if kind == "height" and len(parts) == 3:
            return FallCriterion("height", parts[1], float(parts[2]))
        if kind == "contact" and len(parts) == 2 and parts[1]:
            return FallCriterion("contact", parts[1])
    except ValueError as err:
        if isinstance(err, FallsafeError):
            raise
        raise FallsafeError(f"fall criterion '{text}': the number does not parse") from None
    raise FallsafeError(f"fall criterion '{text}' not understood; expected {CRITERION_HELP}")

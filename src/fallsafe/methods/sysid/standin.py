"""A stand-in for a real quadruped: a second simulation that only records trajectories.

Its parameter values are drawn once from its seed and kept hidden; its contact model
differs from the one identification fits (elliptic friction cones with impedance ratio
10 instead of pyramidal cones, and a wider, stiffer-rising constraint impedance), and its
encoders and IMU add noise. Identification sees only what `record` returns;
`reveal()` is for scoring a fit afterwards.
"""

from __future__ import annotations

import numpy as np

from fallsafe.methods.sysid.protocols import protocol_commands
from fallsafe.methods.sysid.recording import PROTOCOLS, Recording
from fallsafe.methods.sysid.simulate import RobotModel, Simulator

#: the ranges the hidden values are drawn from (uniform; log-uniform for the stiffness)
HIDDEN_RANGES: dict[str, tuple[float, float]] = {
    "kp": (40.0, 90.0),
    "kd": (1.0, 3.5),
    "damping": (0.2, 1.2),
    "contact_stiffness": (2000.0, 15000.0),
    "contact_damping": (50.0, 200.0),
    "friction": (0.5, 1.2),
    "torso_mass": (4.0, 6.5),
    "thigh_mass": (0.8, 1.3),
    "calf_mass": (0.15, 0.35),
}
ANGLE_NOISE = 0.002  # rad, encoder noise (std)
VELOCITY_NOISE = 0.02  # rad/s
TILT_NOISE = 0.002  # rad, IMU roll and pitch
SOLIMP = (0.8, 0.99, 0.003, 0.5, 3.0)
TIPPED = 0.5  # rad of roll or pitch: the robot is falling over


class StandInRobot:
    """A robot whose dynamics the project does not know; it answers commands with states."""

    def __init__(self, seed: int = 0):
        rng = np.random.default_rng(seed)
        self._truth = {}
        for name, (lo, hi) in HIDDEN_RANGES.items():
            if name == "contact_stiffness":
                self._truth[name] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            else:
                self._truth[name] = float(rng.uniform(lo, hi))
        self._robot = RobotModel.quadruped(elliptic_cones=True)
        for model in self._robot.nominal.values():
            floor = model.geom("floor").id
            model.geom_solimp[floor] = SOLIMP
        self._noise = np.random.default_rng(seed + 1)
        self.joint_names = self._robot.joint_names
        self.stand = self._robot.stand

    def record(
        self,
        commands: np.ndarray,
        protocol: list[str] | tuple[str, ...],
        rate_hz: float,
        threads: int = 1,
    ) -> Recording:
        """What the robot's sensors log under `commands` (N, T, 12), each trajectory
        started at rest in the standing pose."""
        protocol = tuple(protocol)
        blank = Recording(
            rate_hz, protocol, self.joint_names, commands, np.zeros((*commands.shape[:2], 26))
        )
        with Simulator(self._robot, threads) as simulator:
            states = simulator.simulate(blank, [self._truth])[0]
        j = len(self.joint_names)
        noise = np.concatenate(
            [np.full(j, ANGLE_NOISE), np.full(j, VELOCITY_NOISE), np.full(2, TILT_NOISE)]
        )
        states = states + self._noise.normal(size=states.shape) * noise
        return Recording(rate_hz, protocol, self.joint_names, commands, states)

    def record_protocols(
        self,
        suspended: int,
        ground: int,
        seconds: float,
        rate_hz: float,
        seed: int,
        threads: int = 1,
    ) -> Recording:
        """`suspended` and `ground` trajectories of `seconds` s under the thesis's
        protocols (`fallsafe.methods.sysid.protocols`), commands drawn from `seed`."""
        protocol = [PROTOCOLS[0]] * suspended + [PROTOCOLS[1]] * ground
        samples = int(round(seconds * rate_hz))
        rng = np.random.default_rng(seed)
        commands = protocol_commands(rng, self.stand, protocol, samples, rate_hz)
        recording = self.record(commands, protocol, rate_hz, threads)
        # A take in which the robot tipped over is discarded and done again, as an
        # operator would (its states would be chaos to fit).
        for _ in range(10):
            tipped = np.flatnonzero(np.abs(recording.states[..., -2:]).max(axis=(1, 2)) > TIPPED)
            if not len(tipped):
                break
            again = [protocol[i] for i in tipped]
            commands[tipped] = protocol_commands(rng, self.stand, again, samples, rate_hz)
            recording = self.record(commands, protocol, rate_hz, threads)
        return recording

    def reveal(self) -> dict[str, float]:
        """The hidden parameter values: for scoring an identification, never for doing one."""
        return dict(self._truth)

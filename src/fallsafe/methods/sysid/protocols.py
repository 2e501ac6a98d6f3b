"""The thesis's two recording protocols for identifying a legged robot.

- `suspended`: the torso held in the air; each joint follows a sum of two sinusoids or a
  sequence of steps about the standing pose (the servos, joint damping and link masses
  show without contact).
- `ground`: standing on the ground; the legs squat, rock and sway together in slow
  sinusoids about the standing pose, keeping all four feet down (the torso's weight and
  the ground's softness and friction show).

Half the trajectories of a suspended set are sinusoids, half steps.
"""

from __future__ import annotations

import numpy as np

#: largest offsets from the standing pose per joint (abduction, hip, knee), rad
SUSPENDED_AMPLITUDE = (0.3, 0.6, 0.6)
GROUND_AMPLITUDE = (0.06, 0.16, 0.32)


def suspended_commands(
    rng: np.random.Generator, stand: np.ndarray, samples: int, rate: float, steps: bool
) -> np.ndarray:
    """Joint targets (samples, J) about `stand`: two sinusoids per joint (0.3-3 Hz), or
    (`steps`) a new random target every 0.3-1 s."""
    joints = len(stand)
    limit = np.tile(SUSPENDED_AMPLITUDE, joints // 3)
    t = np.arange(samples) / rate
    if steps:
        out = np.empty((samples, joints))
        for j in range(joints):
            k = 0
            while k < samples:
                length = max(1, int(rng.uniform(0.3, 1.0) * rate))
                out[k : k + length, j] = rng.uniform(-1.0, 1.0) * limit[j]
                k += length
        return stand + out
    freq = rng.uniform(0.3, 3.0, (2, joints))
    phase = rng.uniform(0, 2 * np.pi, (2, joints))
    weight = rng.uniform(0.2, 0.5, (2, joints))
    wave = sum(weight[i] * np.sin(2 * np.pi * freq[i] * t[:, None] + phase[i]) for i in range(2))
    return stand + limit * wave


def ground_commands(
    rng: np.random.Generator, stand: np.ndarray, samples: int, rate: float
) -> np.ndarray:
    """Joint targets (samples, J) about `stand` for a robot on its four feet: all legs
    squat together (hip +d, knee -2d keeps each foot under its hip) at 0.3-1.2 Hz, while
    the front and rear legs rock against each other and the abductions sway it sideways
    at their own frequencies. Coordinated, so that it never tips over."""
    t = np.arange(samples) / rate
    squat = rng.uniform(0.05, GROUND_AMPLITUDE[1]) * np.sin(2 * np.pi * rng.uniform(0.3, 1.0) * t)
    rock = rng.uniform(0.0, 0.04) * np.sin(
        2 * np.pi * rng.uniform(0.3, 1.2) * t + rng.uniform(0, 2 * np.pi)
    )
    sway = rng.uniform(0.0, GROUND_AMPLITUDE[0]) * np.sin(
        2 * np.pi * rng.uniform(0.3, 1.2) * t + rng.uniform(0, 2 * np.pi)
    )
    offsets = np.zeros((samples, len(stand)))
    for leg in range(len(stand) // 3):
        front = 1.0 if leg < 2 else -1.0  # legs FR, FL, RR, RL
        hip = squat + front * rock
        offsets[:, 3 * leg] = sway
        offsets[:, 3 * leg + 1] = hip
        offsets[:, 3 * leg + 2] = -2.0 * hip
    return stand + offsets


def protocol_commands(
    rng: np.random.Generator, stand: np.ndarray, protocols: list[str], samples: int, rate: float
) -> np.ndarray:
    """Commands (N, samples, J) for each protocol named (see the module's docstring)."""
    out = []
    suspended = 0
    for protocol in protocols:
        if protocol == "suspended":
            out.append(suspended_commands(rng, stand, samples, rate, steps=suspended % 2 == 1))
            suspended += 1
        else:
            out.append(ground_commands(rng, stand, samples, rate))
    return np.stack(out)

"""Scripted Meta-World experts that replace metaworld's own where it misses too often.

A catalogue row names one with `expert = "<name>"` (part of the task's settings, so its demos
and run ids are new); every other task keeps `metaworld.policies`' scripted policy. Measured
with `benchmarks/expert_rates.py` on seeds the catalogue's choice was not tuned on (100 seeds from
1000 and 100 from 1100, 200 steps, success at any step; tasks/metaworld.toml has the figures).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from metaworld.policies import ENV_POLICY_MAP
from metaworld.policies.policy import move

_StickPull = type(ENV_POLICY_MAP["stick-pull-v3"]())


class StickPullHandleToGoal(_StickPull):
    """metaworld's stick-pull policy, except that the pull aims the thermos's handle, not the
    hand, at the goal's y.

    metaworld's policy pulls until the hand reaches the goal; the handle trails the hand by
    about 3 cm and success needs the handle within 12 cm of a goal 11 cm below it, so episodes
    whose goal sits off the handle's x ended 0.5-1 cm short."""

    def get_action(self, obs: np.ndarray) -> np.ndarray:
        """Return the (4,) action for the 39-d state `obs`."""
        o = self._parse_obs(obs)
        target = np.array(self._desired_pos(o), dtype=np.float64)
        stick = o["stick_pos"] + np.array([-0.015, 0.0, 0.03])
        handle = o["obj_pos"] + np.array([-0.015, 0.0, 0.03])
        if abs(stick[0] - handle[0]) <= 0.04:  # the stick is through the handle: pulling
            target[1] = o["goal_pos"][1] + (o["hand_pos"][1] - o["obj_pos"][1])
        action = np.zeros(4, dtype=np.float32)
        action[:3] = move(o["hand_pos"], to_xyz=target, p=25.0)
        action[3] = self._grab_effort(o)
        return action


class DisassembleGripFirst:
    """Disassemble: above the wrench, down onto it, close the gripper for `hold` steps, lift.

    metaworld's policy lifts as soon as the hand is within 3 cm of the grasp height, while the
    fingers are still closing, and the wrench slips back onto the peg; and where the fingers
    land on the wrench's handle the hand never gets within 3 cm and never closes. This one also
    closes when the hand stops descending near the wrench, and lifts only after `hold` steps of
    full grip (stateful: `reset()` at each episode start)."""

    hold = 10

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget the episode: open gripper, not yet closing."""
        self._closing = 0
        self._last_z: float | None = None

    def get_action(self, obs: np.ndarray) -> np.ndarray:
        """Return the (4,) action for the 39-d state `obs`."""
        hand, wrench = obs[:3], obs[4:7]
        grasp = wrench + np.array([-0.02, 0.0, 0.01])
        off_xy = float(np.linalg.norm(hand[:2] - grasp[:2]))
        stalled = self._last_z is not None and abs(hand[2] - self._last_z) < 5e-4
        self._last_z = float(hand[2])
        at_grasp = off_xy <= 0.02 and (
            abs(hand[2] - grasp[2]) <= 0.03 or (stalled and hand[2] < grasp[2] + 0.06)
        )
        grip = -1.0
        if self._closing >= self.hold:
            target, grip = hand + np.array([0.0, 0.0, 0.1]), 1.0
        elif self._closing or at_grasp:
            self._closing += 1
            target, grip = grasp, 1.0
        elif off_xy > 0.02:
            target = grasp + np.array([0.0, 0.0, 0.1])
        else:
            target = grasp
        action = np.zeros(4, dtype=np.float32)
        action[:3] = move(hand, to_xyz=target, p=10.0)
        action[3] = grip
        return action


EXPERTS: dict[str, type[Any]] = {
    "stick-pull-handle-to-goal": StickPullHandleToGoal,
    "disassemble-grip-first": DisassembleGripFirst,
}

"""The Adroit experts: an MPPI planner with one smooth task cost per task (door, hammer, pen),
on a private MjData of the env's model. Parameters in tasks/adroit.toml `[planner]`."""

from __future__ import annotations

from typing import Any

import numpy as np

from mp1bench.envs.render import import_mujoco
from mp1bench.errors import UserError

_EXPERT_SEED_TAG = 0xAD401  # mixes into the planner's seed so it differs from the env's stream


# --- task costs for the planner: smooth versions of the envs' dense-reward terms ---------------


class DoorCost:
    """Palm to handle, turn the latch, then swing the hinge to 1.57 rad."""

    def __init__(self, model: Any) -> None:
        self.palm = model.site("S_grasp").id
        self.handle = model.site("S_handle").id
        self.hinge = int(model.jnt_qposadr[model.joint("door_hinge").id])
        self.latch = int(model.jnt_qposadr[model.joint("latch").id])

    def __call__(self, data: Any) -> float:
        """Return the cost of `data`'s current state."""
        reach = np.linalg.norm(data.site_xpos[self.palm] - data.site_xpos[self.handle])
        hinge = data.qpos[self.hinge]
        latch = min(data.qpos[self.latch], 1.0)
        return float(reach + 2.0 * (1.57 - hinge) + 0.5 * (1.0 - latch) * (hinge < 0.3))


class HammerCost:
    """Palm to hammer, hammer head to nail, nail to its goal depth."""

    def __init__(self, model: Any) -> None:
        self.palm = model.site("S_grasp").id
        self.hammer = model.body("Object").id
        self.head = model.site("tool").id
        self.nail = model.site("S_target").id
        self.goal = model.site("nail_goal").id

    def __call__(self, data: Any) -> float:
        """Return the cost of `data`'s current state."""
        sx = data.site_xpos
        grasp = np.linalg.norm(sx[self.palm] - data.xpos[self.hammer])
        strike = np.linalg.norm(sx[self.head] - sx[self.nail])
        drive = np.linalg.norm(sx[self.nail] - sx[self.goal])
        return float(grasp + strike + 10.0 * drive)


class PenCost:
    """Pen position and orientation error to the target, and a drop penalty that starts while
    the pen is still in the hand (z < 0.22; it rests at 0.25). Position costs `pos_weight` per
    metre plus `pos_margin_weight` per metre past 0.04 (success needs < 0.075), orientation
    `orient_weight` * (1 - cosine similarity) (success needs similarity > 0.95)."""

    def __init__(
        self,
        model: Any,
        pos_weight: float = 5.0,
        pos_margin_weight: float = 20.0,
        orient_weight: float = 1.0,
    ) -> None:
        self.pen = model.body("Object").id
        self.goal = model.site("eps_ball").id
        self.top, self.bottom = model.site("object_top").id, model.site("object_bottom").id
        self.goal_top = model.site("target_top").id
        self.goal_bottom = model.site("target_bottom").id
        self.weights = (float(pos_weight), float(pos_margin_weight), float(orient_weight))

    def __call__(self, data: Any) -> float:
        """Return the cost of `data`'s current state."""
        w_pos, w_margin, w_orient = self.weights
        sx = data.site_xpos
        pos = data.xpos[self.pen]
        axis = sx[self.top] - sx[self.bottom]
        goal_axis = sx[self.goal_top] - sx[self.goal_bottom]
        similarity = axis @ goal_axis / (np.linalg.norm(axis) * np.linalg.norm(goal_axis))
        dist = np.linalg.norm(pos - sx[self.goal])
        miss = w_pos * dist + w_margin * max(0.0, dist - 0.04)
        dropped = 5.0 * (pos[2] < 0.075) + 20.0 * max(0.0, 0.22 - pos[2])
        return float(miss + w_orient * (1.0 - similarity) + dropped)


COSTS = {"door": DoorCost, "hammer": HammerCost, "pen": PenCost}


class AdroitPlanner:
    """MPPI on a private MjData of the env's model, `iterations` iterations per control step.

    Each call saves the env's full integration state, rolls out `samples` action sequences of
    `horizon` env steps (the env's frame skip, ctrl = act_mean + a * act_rng as the env does)
    and weights them by softmin of the summed task cost; the weighted plan is the centre of the
    next iteration's samples, and after the last one the call returns its first action. The
    plan is then shifted by one step and warm-starts the next call. Noise is
    drawn at `knots` knots and linearly interpolated; sample 0 is the noise-free plan. The
    generator is seeded from `env.episode_seed` at each new episode, so the same env seed gives
    the same actions.

    `smoothing` = b in [0, 1) low-pass filters what is executed: the env gets
    e_t = b e_(t-1) + (1 - b) a_t of the plan's action a_t (e_0 = 0, the plan's start), and the
    rollouts apply the same filter, so the planner plans through it. b = 0 (the default) is
    plain MPPI; b > 0 shrinks the planner's step-to-step noise in what the demos record.

    `feedback = true` makes the planner a deterministic function of the state: every call
    starts from the zero plan (no warm start) and draws the same noise (a generator reseeded
    at each call), so the same state always gives the same action, as an RL expert's does.
    """

    def __init__(self, task: str, cost: str, params: dict[str, Any]) -> None:
        self.task = task
        self.cost_name = cost
        self.samples = int(params["samples"])
        self.horizon = int(params["horizon"])
        self.knots = int(params["knots"])
        self.noise_std = float(params["noise_std"])
        self.temperature = float(params["temperature"])
        self.iterations = int(params.get("iterations", 1))
        self.cost_weights = dict(params.get("cost", {}))
        self.smoothing = float(params.get("smoothing", 0.0))
        self.feedback = bool(params.get("feedback", False))
        if not 0.0 <= self.smoothing < 1.0:
            raise UserError(f"{task}: planner smoothing must be in [0, 1), got {self.smoothing}")
        if min(self.samples, self.horizon, self.knots, self.iterations) < 1:
            raise UserError(f"{task}: planner samples, horizon, knots and iterations must be >= 1")
        self._episode: tuple[int, int] | None = None
        self._interp = _interpolation_matrix(self.horizon, self.knots)

    def _start_episode(self, env: Any) -> None:
        mujoco = import_mujoco()
        model = env.model
        self._mujoco = mujoco
        self._model = model
        self._data = mujoco.MjData(model)
        self._spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._state = np.zeros(mujoco.mj_stateSize(model, self._spec))
        self._cost = COSTS[self.cost_name](model, **self.cost_weights)
        self._act_mean = np.asarray(env.raw.act_mean, dtype=np.float64)
        self._act_rng = np.asarray(env.raw.act_rng, dtype=np.float64)
        self._frame_skip = int(env.raw.frame_skip)
        self._plan = np.zeros((self.horizon, model.nu))  # mid-range servo targets: a loose grip
        self._executed = np.zeros(model.nu)  # the filter's state (smoothing > 0)
        self._rng = np.random.default_rng([_EXPERT_SEED_TAG, int(env.episode_seed)])
        self._episode = (id(env), env.episode_id)

    def _rollout_cost(self, actions: np.ndarray) -> float:
        """Return the summed cost of `actions` (H, nu) from the saved state."""
        mujoco, model, data = self._mujoco, self._model, self._data
        mujoco.mj_setState(model, data, self._state, self._spec)
        total = 0.0
        for action in self._filtered(actions):
            data.ctrl[:] = self._act_mean + action * self._act_rng
            mujoco.mj_step(model, data, nstep=self._frame_skip)
            total += self._cost(data)
        return total

    def __call__(self, env: Any, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Return the (nu,) float32 action in [-1, 1] for the env's current state."""
        if self._episode != (id(env), env.episode_id):
            self._start_episode(env)
        self._mujoco.mj_getState(self._model, env.data, self._state, self._spec)
        plan = self._plan
        if self.feedback:  # a function of the state alone: no warm start, the same noise
            plan = np.zeros_like(plan)
            self._rng = np.random.default_rng([_EXPERT_SEED_TAG])
        for _ in range(self.iterations):
            plan = self._refine(plan)
        self._plan = np.concatenate([plan[1:], plan[-1:]])
        if self.smoothing > 0.0:
            self._executed = self._filtered(plan[:1])[0]
            return self._executed.astype(np.float32)
        return plan[0].astype(np.float32)

    def _filtered(self, actions: np.ndarray) -> np.ndarray:
        """Return what is executed for the plan `actions` (H, nu) from the filter's state."""
        b = self.smoothing
        if b == 0.0:
            return actions
        out = np.empty_like(actions)
        last = self._executed
        for i, action in enumerate(actions):
            last = out[i] = b * last + (1.0 - b) * action
        return out

    def _refine(self, plan: np.ndarray) -> np.ndarray:
        """Return the softmin-weighted mean of `samples` noisy copies of `plan` (H, nu)."""
        noise = self._rng.normal(0.0, self.noise_std, (self.samples, self.knots, self._model.nu))
        noise[0] = 0.0
        candidates = np.clip(plan[None] + self._interp @ noise, -1.0, 1.0)
        costs = np.array([self._rollout_cost(c) for c in candidates])
        spread = max(float(costs.max() - costs.min()), 1e-9)
        weights = np.exp(-(costs - costs.min()) / (self.temperature * spread))
        return np.tensordot(weights / weights.sum(), candidates, axes=1)


def _interpolation_matrix(horizon: int, knots: int) -> np.ndarray:
    """Return the (horizon, knots) matrix that linearly interpolates knot values over steps."""
    if knots == 1:
        return np.ones((horizon, 1))
    at = np.linspace(0.0, knots - 1, horizon)
    eye = np.eye(knots)
    return np.stack([np.interp(at, np.arange(knots), eye[k]) for k in range(knots)], axis=1)

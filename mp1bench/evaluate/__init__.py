"""Evaluation: rollouts of a policy in its task's envs (`rollout`), and the evaluation of a
run's policy with its seeds, envs, inference path, videos and variants (`evaluator`)."""

from mp1bench.evaluate.rollout import (
    LATENCY_CALLS,
    ActFn,
    EvalResult,
    episode_generator,
    expert_actor,
    rollout,
    stack_history,
    time_calls,
)

__all__ = [
    "LATENCY_CALLS",
    "ActFn",
    "EvalResult",
    "episode_generator",
    "expert_actor",
    "rollout",
    "stack_history",
    "time_calls",
]

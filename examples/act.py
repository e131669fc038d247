"""Load a trained policy and act with it: one evaluation episode of its task, as your own
control loop would run it (an observation window in, an action chunk out).

    python examples/act.py results/demo/runs/4e21296a5cc3   # a run's weights folder, final.pt
                                                           # or run id (after `make demo`)
"""

from __future__ import annotations

import sys
from collections import deque

import numpy as np

import mp1bench
from mp1bench import registry


def main(where: str, seed: int = 1) -> bool:
    """Run one episode of the policy at `where` on its task; return whether it succeeded."""
    policy = mp1bench.load_policy(where)
    shapes, spec = policy.shapes, policy.run_spec  # what it was trained for
    suite, _ = registry.find_task(spec.task)
    env = suite.make_env(spec.task, seed, shapes.num_points)
    obs, _ = env.reset(seed=seed)
    window = deque([obs] * shapes.n_obs_steps, maxlen=shapes.n_obs_steps)  # first frame repeated
    success, steps, done = False, 0, False
    while not done:
        batch = {k: np.stack([o[k] for o in window])[None] for k in ("point_cloud", "agent_pos")}
        actions = policy.predict_action(batch)[0]  # (n_action_steps, Da), numpy in, numpy out
        for action in actions:
            obs, _reward, terminated, truncated, info = env.step(action)
            window.append(obs)
            steps += 1
            success = success or info["success"]
            done = terminated or truncated or success
            if done:
                break
    env.close()
    print(
        f"{spec.method} on {spec.task} (run {spec.run_id}, seed {spec.seed}): "
        f"{'success' if success else 'no success'} after {steps} steps"
    )
    return success


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])

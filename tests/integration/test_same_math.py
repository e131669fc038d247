"""The same math: 30 training steps of each method on a real demo store follow the trajectory
recorded from the code before the training fast paths (tests/fixtures/trajectories.npz),
within 1e-5 relative in every step's loss and in the EMA weights at the end.

Record the fixture again (only for a change that is meant to change the numbers, with a
method or train version bump): `python tests/integration/test_same_math.py --record`.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch

from mp1bench.profiles import resolve
from mp1bench.train.steps import train_epoch
from mp1bench.train.trainer import Trainer

pytestmark = pytest.mark.slow

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "trajectories.npz"
METHODS = ("mp1", "dp3", "simple_dp3", "flowpolicy")
TASK, STEPS, SEED = "reach", 30, 0
TOLERANCE = 1e-5


def trajectory(method: str, results: Path, data: Path) -> dict[str, np.ndarray]:
    """Return {"loss": (STEPS,), "ema": flat EMA weights} of STEPS smoke-profile steps of
    `method` on TASK, set up exactly as the Trainer sets a run up (seeds, demos, schedule)."""
    spec, *_ = resolve(method, TASK, SEED, "smoke")
    trainer = Trainer(spec, results=results, data=data, progress=False)
    loop = trainer._start_loop()
    cpu = torch.device("cpu")
    losses: list[float] = []
    epoch = 0
    while len(losses) < STEPS:
        for batch in trainer._loader(epoch):
            losses.append(train_epoch(loop, [batch], cpu, epoch))
            if len(losses) == STEPS:
                break
        epoch += 1
    loop.logger.close()
    ema = torch.cat([p.detach().reshape(-1) for p in loop.ema.model.parameters()])
    return {"loss": np.asarray(losses), "ema": sketch(ema.double()).numpy()}


def sketch(x: torch.Tensor, width: int = 4096) -> torch.Tensor:
    """Return a count sketch (width,) of the flat vector x: each entry added with a random sign
    into a random bucket (fixed seed). Its norms approximate x's, so ||S(a - b)|| / ||S(b)|| is
    the relative distance of two weight vectors to a few per cent, in 32 kB instead of MBs."""
    gen = torch.Generator().manual_seed(20261221)
    bucket = torch.randint(0, width, x.shape, generator=gen)
    sign = torch.randint(0, 2, x.shape, generator=gen, dtype=x.dtype) * 2 - 1
    return torch.zeros(width, dtype=x.dtype).index_add_(0, bucket, sign * x)


def relative(new: np.ndarray, old: np.ndarray) -> float:
    """Return ||new - old|| / ||old|| in float64."""
    new, old = np.asarray(new, np.float64), np.asarray(old, np.float64)
    return float(np.linalg.norm(new - old) / np.linalg.norm(old))


@pytest.mark.parametrize("method", METHODS)
def test_thirty_steps_follow_the_recorded_trajectory(method, tmp_path, data_root):
    recorded = np.load(FIXTURE)
    got = trajectory(method, tmp_path / "results", data_root)
    losses = np.abs(got["loss"] - recorded[f"{method}/loss"]) / np.abs(recorded[f"{method}/loss"])
    assert losses.max() <= TOLERANCE, (method, int(losses.argmax()), float(losses.max()))
    assert relative(got["ema"], recorded[f"{method}/ema"]) <= TOLERANCE


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true", help="write the fixture from this code")
    args = ap.parse_args()
    torch.set_num_threads(1)
    out: dict[str, np.ndarray] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for method in METHODS:
            got = trajectory(method, Path(tmp) / "results", Path(tmp) / "data")
            out.update({f"{method}/{k}": v for k, v in got.items()})
            if FIXTURE.exists() and not args.record:
                old = np.load(FIXTURE)
                loss = np.max(np.abs(got["loss"] / old[f"{method}/loss"] - 1))
                ema = relative(got["ema"], old[f"{method}/ema"])
                print(f"{method}: loss {loss:.2e}, ema {ema:.2e}")
    if args.record:
        np.savez_compressed(FIXTURE, **out)
        print(f"wrote {FIXTURE} ({FIXTURE.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    sys.exit(main())

"""The fast inference path of a U-Net policy: preallocated noise and observation buffers,
inference mode, optionally torch.compile and a captured CUDA graph (see
`UnetPolicy.enable_fast_inference`)."""

from __future__ import annotations

from typing import Any

import torch

from mp1bench.interface import Batch


class FastPredict:
    """The fast inference path of one UnetPolicy at one batch size (see enable_fast_inference).

    Holds no reference cycle through nn.Module registration: it is a plain attribute."""

    def __init__(
        self,
        policy: Any,
        batch: int,
        device: torch.device,
        cuda_graph: bool,
        compile: bool,
        obs_example: Batch | None,
    ) -> None:
        self.policy = policy
        self.batch = batch
        self.device = device
        dtype = policy._param_like().dtype
        self.noise = torch.empty(policy.noise_shape(batch), device=device, dtype=dtype)
        self.fn = (
            torch.compile(policy._predict_window, dynamic=False)
            if compile
            else policy._predict_window
        )
        self.graph: torch.cuda.CUDAGraph | None = None
        self.obs_shapes: dict[str, tuple[int, ...]] | None = None
        if cuda_graph:
            self._capture(obs_example, dtype)

    def _capture(self, obs_example: Batch | None, dtype: torch.dtype) -> None:
        s = self.policy.shapes
        b, to = self.batch, s.n_obs_steps
        if obs_example is None:
            obs_example = {
                "point_cloud": torch.zeros(b, to, s.num_points, 3),
                "agent_pos": torch.zeros(b, to, s.agent_pos_dim),
            }
        self.static = {
            k: obs_example[k][:, :to].to(self.device, dtype).clone()
            for k in ("point_cloud", "agent_pos")
        }
        self.obs_shapes = {k: tuple(v.shape) for k, v in self.static.items()}
        self.noise.normal_()
        args = (self.static["point_cloud"], self.static["agent_pos"], self.noise)
        with torch.inference_mode():
            side = torch.cuda.Stream(self.device)
            side.wait_stream(torch.cuda.current_stream(self.device))
            with torch.cuda.stream(side):  # warm-up (lazy init, cuDNN plans) off the capture
                for _ in range(3):
                    self.fn(*args)
            torch.cuda.current_stream(self.device).wait_stream(side)
            graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(graph):
                self.out = self.fn(*args)
            torch.cuda.synchronize(self.device)
        self.graph = graph

    def accepts(self, obs: Batch, noise: torch.Tensor | None) -> bool:
        """Return True if this call can take the fast path (batch and shapes as enabled)."""
        pc = obs["point_cloud"]
        if pc.shape[0] != self.batch or (noise is not None and noise.shape != self.noise.shape):
            return False
        if self.obs_shapes is not None:
            n_obs = self.policy.shapes.n_obs_steps
            return all(
                tuple(obs[k][:, :n_obs].shape) == shape for k, shape in self.obs_shapes.items()
            )
        return True

    def __call__(
        self, obs: Batch, generator: torch.Generator | None, noise: torch.Tensor | None
    ) -> torch.Tensor:
        if noise is not None:
            self.noise.copy_(noise)
        elif generator is None or generator.device == self.noise.device:
            self.noise.normal_(generator=generator)
        else:  # same numbers as the plain path: drawn on the generator's device, then moved
            self.noise.copy_(self.policy.draw_noise(self.batch, generator))
        if self.graph is None:
            return self.fn(obs["point_cloud"], obs["agent_pos"], self.noise)
        n_obs = self.policy.shapes.n_obs_steps
        self.static["point_cloud"].copy_(obs["point_cloud"][:, :n_obs])
        self.static["agent_pos"].copy_(obs["agent_pos"][:, :n_obs])
        self.graph.replay()
        return self.out.clone()  # the static output is overwritten by the next replay

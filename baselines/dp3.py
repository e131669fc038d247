"""DP3: a DDPM over action sequences (x0 prediction, cosine betas) sampled with DDIM steps."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from diffusers import DDIMScheduler, DDPMScheduler

from mp1bench.config import INFERENCE_ONLY, check_choice, check_range
from mp1bench.interface import Shapes
from mp1bench.policies.base import UnetPolicy, UnetPolicyConfig


@dataclass(frozen=True)
class DP3Config(UnetPolicyConfig):
    """DP3's hyper-parameters; defaults are the paper's (255M U-Net, 100 DDPM steps, 10 DDIM).

    The U-Net sees integer DDPM timesteps 0..num_train_timesteps-1, so `time_scale` stays 1.
    """

    num_train_timesteps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    beta_start: float = 1e-4  # used by the "linear" schedules only
    beta_end: float = 2e-2
    prediction_type: str = "sample"  # x0; or "epsilon"
    clip_sample: bool = True
    ddim_steps: int = field(default=10, metadata=INFERENCE_ONLY)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("policy", "num_train_timesteps", self.num_train_timesteps, 2, 10000)
        check_choice(
            "policy",
            "beta_schedule",
            self.beta_schedule,
            ("squaredcos_cap_v2", "linear", "scaled_linear"),
        )
        check_choice("policy", "prediction_type", self.prediction_type, ("sample", "epsilon"))
        check_range("policy", "ddim_steps", self.ddim_steps, 1, self.num_train_timesteps)


class DP3Policy(UnetPolicy):
    """DP3 on the shared encoder and U-Net: denoising loss in training, DDIM (eta 0) to act."""

    name = "dp3"
    config_class = DP3Config

    def __init__(self, config: DP3Config, shapes: Shapes) -> None:
        super().__init__(config, shapes)
        kwargs = dict(
            num_train_timesteps=config.num_train_timesteps,
            beta_start=config.beta_start,
            beta_end=config.beta_end,
            beta_schedule=config.beta_schedule,
            clip_sample=config.clip_sample,
            prediction_type=config.prediction_type,
        )
        self.train_scheduler = DDPMScheduler(variance_type="fixed_small", **kwargs)
        self.ddim = DDIMScheduler(set_alpha_to_one=True, steps_offset=0, **kwargs)

    @property
    def nfe(self) -> int:
        return self.config.ddim_steps

    def timesteps(self) -> torch.Tensor:
        """Return the DDIM timesteps one `sample` call visits, in order (e.g. 90, 80, ..., 0)."""
        self.ddim.set_timesteps(self.config.ddim_steps)
        return self.ddim.timesteps

    def loss(self, action: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, dict]:
        b = action.shape[0]
        noise = torch.randn_like(action)
        steps = torch.randint(
            0, self.config.num_train_timesteps, (b,), device=action.device, dtype=torch.long
        )
        noisy = self.train_scheduler.add_noise(action, noise, steps)
        pred = self.net(noisy, steps.to(action.dtype), cond)
        target = action if self.config.prediction_type == "sample" else noise
        loss = F.mse_loss(pred, target)
        return loss, {"loss": loss.detach()}

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        x = noise
        ones = torch.ones(x.shape[0], device=x.device, dtype=x.dtype)
        for t in self.timesteps():
            out = self.net(x, ones * float(t), cond)
            x = self.ddim.step(out, int(t), x, eta=0.0).prev_sample
        return x

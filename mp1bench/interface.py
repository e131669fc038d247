"""The Policy interface every method implements, and the shapes a policy is built for."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar

import torch
from torch import nn

from mp1bench.nn.normalizer import MinMaxNormalizer

Batch = dict[str, torch.Tensor]


@dataclass(frozen=True)
class Shapes:
    """Sizes of a task's data that a policy's networks are built for."""

    num_points: int
    agent_pos_dim: int
    action_dim: int
    horizon: int = 4
    n_obs_steps: int = 2
    n_action_steps: int = 3


class PolicyDefaults:
    """The members of the policy interface that have a default: `act` (from
    `predict_action`), `network` (the attribute `net`), `version`, `train_defaults` and
    `diagnostics`. Policy has them; the registry gives them to a plugin that implements the
    interface by hand (mp1bench.contract.with_defaults), its own definitions winning."""

    version: ClassVar[int] = 1
    diagnostics: bool = False
    train_defaults: ClassVar[Mapping[str, Any]] = MappingProxyType({})

    def act(self, obs: Batch, generators: Sequence[torch.Generator]) -> torch.Tensor:
        """Return actions (B, n_action_steps, Da) for B observation windows of B episodes,
        episode i's noise drawn from generators[i] (evaluation calls this). The default is
        `predict_action(obs)`, right for a policy that draws no noise; a sampling policy
        overrides it (UnetPolicy does)."""
        return self.predict_action(obs)  # type: ignore[attr-defined]

    @property
    def network(self) -> nn.Module:
        """Return the module whose calls `nfe` counts (default: the attribute `net`)."""
        net = getattr(self, "net", None)
        if not isinstance(net, nn.Module):
            raise NotImplementedError(
                f"{type(self).__name__} has no `net` module: define `network`"
            )
        return net


class Policy(nn.Module, PolicyDefaults, ABC):
    """A trainable, sampleable point-cloud policy.

    Subclasses set `name` and `config_class` (a frozen dataclass of hyper-parameters) and are
    registered under the `mp1bench.policies` entry-point group. `version` is part of every run
    id: bump it whenever a change to the method's code changes its numbers, so that old runs are
    not resumed or reported as the new method's. `train_defaults` are the method's own training
    settings (TrainConfig keys, e.g. the released code's sampler `pad_after`), applied above
    TrainConfig's defaults and below any profile or override.

    Subclassing is the easy way, not the only one: a plugin may implement the interface by
    hand (an `nn.Module` with `name`, `config_class`, `__init__(config, shapes)`,
    `set_normalizer`, `compute_loss`, `predict_action` and `nfe`); the registry checks those
    members when it loads the plugin, refuses it in one line naming what is missing, and adds
    PolicyDefaults' members that it does not define.
    """

    name: ClassVar[str]
    config_class: ClassVar[type]

    def __init__(self, config: Any, shapes: Shapes) -> None:
        super().__init__()
        self.config = config
        self.shapes = shapes
        self.normalizer = MinMaxNormalizer(
            {"point_cloud": 3, "agent_pos": shapes.agent_pos_dim, "action": shapes.action_dim}
        )

    def set_normalizer(self, normalizer: MinMaxNormalizer) -> None:
        """Copy the fitted statistics of `normalizer` into this policy."""
        self.normalizer.load_state_dict(normalizer.state_dict())

    @abstractmethod
    def compute_loss(self, batch: Batch) -> tuple[torch.Tensor, dict[str, float | torch.Tensor]]:
        """Return (scalar loss, logs) for a batch of `point_cloud (B, To, N, 3)`,
        `agent_pos (B, To, Ds)`, `action (B, H, Da)` in data units. Log values are floats or
        detached 0-d tensors (better: no host synchronisation per value); the trainer reads
        them only when a logger is on. While `diagnostics` is True (a logger is on) a policy
        may add costly diagnostic values."""

    @abstractmethod
    def predict_action(self, obs: Batch) -> torch.Tensor:
        """Return actions (B, n_action_steps, Da) in env units for an observation window."""

    @property
    @abstractmethod
    def nfe(self) -> int:
        """Return the network evaluations one `predict_action` call makes (calls of
        `network`; the contract test counts them with a forward hook)."""

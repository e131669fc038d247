"""The train config shared by every policy (optimisation, data, evaluation schedule and
runtime settings), the field metadata that says which settings are part of a run's id, and
the epochs a config evaluates."""

from __future__ import annotations

from dataclasses import dataclass, field

from mp1bench.checks import check_choice, check_positive, check_range
from mp1bench.errors import UserError

INFERENCE_ONLY = {"inference_only": True}
"""Field metadata: a runtime setting, left out of the run_id: it changes where, how fast or
with what side output a run goes (device, evaluation workers, videos, logger), or only how a
trained policy samples (NFE, DDIM steps: an inference-only variant re-evaluates with it)."""

PACE_ONLY = {"pace_only": True}
"""Field metadata: part of the run_id (profiles set it, and run ids stay as they are), but it
changes only how fast a run goes, never its recorded numbers: a re-evaluation of a trained
run may set it, and a variant's numbers are compared without it."""

ID_IF_SET = {"id_if_set": True}
"""Field metadata: the field is part of the run_id only when it differs from its default (a
setting added after runs were recorded leaves their run ids as they are)."""

FINAL_FIRST_EPISODE = 10_000
"""The first episode index of the final-weights evaluation (train.final_episodes): the
periodic evaluations use episodes 0 .. eval_episodes - 1, so these seeds are held out of the
top-5 selection."""

PRECISIONS = ("fp32", "tf32", "bf16")
"""The values of train.precision (mp1bench.nn.precision applies them)."""


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation, data and evaluation-schedule settings shared by every policy, in groups;
    one flat dataclass because its canonical JSON (flat) is what run ids hash."""

    # -- optimisation and schedule -----------------------------------------------------------
    epochs: int = 1000
    batch_size: int = 128
    lr: float = 1e-4
    betas: tuple[float, float] = (0.95, 0.999)
    weight_decay: float = 1e-6
    fused_optimizer: bool = True  # torch's fused AdamW (equal to rounding, not bitwise)
    # fp32 | tf32 (TF32 matmuls and convolutions, GPUs from Ampere on) | bf16 (autocast for the
    # nets; targets and losses in fp32); TF32 is off unless asked; in the run id when not fp32
    precision: str = field(default="fp32", metadata=ID_IF_SET)
    warmup_steps: int = 500
    schedule_epochs: int = 0  # cosine schedule length in epochs; 0 means `epochs`
    ema_power: float = 0.75
    ema_max: float = 0.9999
    # -- data --------------------------------------------------------------------------------
    n_demos: int = 10
    demo_seed: int = 0  # every training seed uses the same demos, as the paper does
    num_points: int = 512
    horizon: int = 4
    n_obs_steps: int = 2
    n_action_steps: int = 3  # actions executed per chunk
    # windows run past an episode's end by pad_after steps (edge-padded); -1: n_action_steps - 1
    # as DP3 (MP1's and FlowPolicy's releases set 3 through their train_defaults)
    pad_after: int = -1
    val_ratio: float = 0.0  # share of demo episodes held out of training (DP3: at least one)
    # -- evaluation --------------------------------------------------------------------------
    eval_every: int = 200
    # the epochs evaluated, listed (e.g. dense early, sparse late); empty: every eval_every
    eval_epochs: tuple[int, ...] = field(default=(), metadata=ID_IF_SET)
    eval_last: bool = True  # also evaluate the last epoch when it is not a multiple of eval_every
    eval_episodes: int = 20
    # evaluation episodes run in lockstep with one batched policy call per chunk; part of the
    # run id, as a batched call is not bitwise a batch-1 call (about 1e-6 apart); 1: sequential
    eval_batch: int = 1
    # after training, the final EMA weights on this many held-out episodes (episode indices
    # from FINAL_FIRST_EPISODE: env seeds no periodic evaluation uses, the same for every
    # method), recorded as the variant "final<N>"; 0: none (the paper's protocol has none)
    final_episodes: int = field(default=0, metadata=ID_IF_SET)
    episode_length: int = 0  # evaluation episode length; 0: the task's own (catalogue)
    # "task": the task's rule on every step; "released": the released runners' view, which sees
    # only the last n_obs_steps steps of each chunk ("any" tasks: success if any chunk's tail
    # has one; "final" tasks: the mean over the last chunk's tail, so 0, 0.5 or 1)
    success_rule: str = "task"
    # -- checkpoints -------------------------------------------------------------------------
    ckpt_every: int = 50
    # also checkpoint at the end of an epoch once this many minutes passed since the last
    # checkpoint (0: by epochs only); one ckpt.pt is kept, replaced atomically
    ckpt_every_min: float = field(default=0.0, metadata=INFERENCE_ONLY)
    # -- runtime: where and how fast a run goes (not in the run id, or pace only) -------------
    # evaluation envs stepped in this many worker processes (1: in this process); the
    # per-episode results are the same either way
    eval_workers: int = field(default=1, metadata=INFERENCE_ONLY)
    num_threads: int = field(default=0, metadata=PACE_ONLY)  # 0 leaves torch's default
    device: str = field(default="auto", metadata=INFERENCE_ONLY)
    # evaluation's predict_action: plain | fast (noise buffer) | compile (fast + torch.compile,
    # 0.8x on CPU at cpu size, outputs within 1e-6) | graph (fast + CUDA graph, CUDA only)
    inference_path: str = field(default="plain", metadata=INFERENCE_ONLY)
    # mirror losses and evaluations to none | tensorboard | wandb (none: $MP1BENCH_LOGGER)
    logger: str = field(default="none", metadata=INFERENCE_ONLY)
    # save the first K episodes of each evaluation as GIFs (RGB beside the cloud) in the run's
    # records folder, videos/; 0 (the default) renders no colour image at all
    eval_video: int = field(default=0, metadata=INFERENCE_ONLY)

    def __post_init__(self) -> None:
        for name in (
            "epochs",
            "batch_size",
            "n_demos",
            "num_points",
            "horizon",
            "n_obs_steps",
            "eval_batch",
            "eval_every",
            "eval_episodes",
            "ckpt_every",
            "n_action_steps",
        ):
            if getattr(self, name) < 1:
                raise UserError(f"train.{name}={getattr(self, name)} must be at least 1")
        check_positive("train", "lr", self.lr)
        check_positive("train", "ema_power", self.ema_power)
        for name in ("weight_decay", "warmup_steps", "schedule_epochs", "demo_seed"):
            check_positive("train", name, getattr(self, name), strict=False)
        for name in ("num_threads", "eval_video", "ckpt_every_min"):
            check_positive("train", name, getattr(self, name), strict=False)
        if self.eval_workers < 1:
            raise UserError(f"train.eval_workers={self.eval_workers} must be at least 1")
        check_range("train", "ema_max", self.ema_max, 0.0, 1.0, open_hi=True)
        if len(self.betas) != 2:
            raise UserError(f"train.betas={list(self.betas)} must be two numbers")
        for beta in self.betas:
            check_range("train", "betas", beta, 0.0, 1.0, open_hi=True)
        if self.n_obs_steps - 1 + self.n_action_steps > self.horizon:
            raise UserError(
                f"train.n_action_steps={self.n_action_steps} does not fit: executed actions start"
                f" at n_obs_steps-1={self.n_obs_steps - 1} of horizon {self.horizon}"
            )
        if not -1 <= self.pad_after < self.horizon:
            raise UserError(f"train.pad_after={self.pad_after} must lie in [-1, horizon - 1]")
        listed = list(self.eval_epochs)
        if listed != sorted(set(listed)) or any(not 0 <= e <= self.epochs for e in listed):
            raise UserError(
                f"train.eval_epochs={listed} must be increasing epochs in [0, {self.epochs}]"
            )
        check_range("train", "val_ratio", self.val_ratio, 0.0, 0.99)
        check_range("train", "episode_length", self.episode_length, 0, 10**6)
        check_range("train", "final_episodes", self.final_episodes, 0, 10**6)
        check_choice("train", "success_rule", self.success_rule, ("task", "released"))
        check_choice("train", "device", self.device, ("auto", "cpu", "cuda"))
        check_choice("train", "precision", self.precision, PRECISIONS)
        check_choice(
            "train", "inference_path", self.inference_path, ("plain", "fast", "compile", "graph")
        )
        check_choice("train", "logger", self.logger, ("none", "tensorboard", "wandb"))

    @property
    def pad_after_steps(self) -> int:
        """Return the sampler's pad_after (resolving -1 to n_action_steps - 1)."""
        return self.n_action_steps - 1 if self.pad_after < 0 else self.pad_after


def eval_epochs(cfg: TrainConfig) -> list[int]:
    """Return the epochs evaluated: those `eval_epochs` lists, or if it is empty 0, eval_every,
    2 eval_every, ...; and with `eval_last` the last one too.

    Epoch indices run from 0 to `cfg.epochs` inclusive: epochs=1000 evaluates 0, 200, ...,
    1000 (six evaluations at paper scale); the released code's loop (epochs=1004, eval_last
    off) evaluates the same six epochs and trains four more.
    """
    every = max(1, cfg.eval_every)
    epochs = set(cfg.eval_epochs) or set(range(0, cfg.epochs + 1, every))
    return sorted(epochs | {cfg.epochs} if cfg.eval_last else epochs)

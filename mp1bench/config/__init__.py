"""Frozen dataclass configs (`train`), `key=value` overrides type-checked through OmegaConf
structured configs (`overrides`), canonical JSON and the stable run_id of a run spec (`spec`).
Everything is importable from `mp1bench.config`; the checks are re-exported for plugins."""

from mp1bench.checks import check_choice as check_choice  # re-exported: the plugin API
from mp1bench.checks import check_keys as check_keys
from mp1bench.checks import check_positive as check_positive
from mp1bench.checks import check_range as check_range
from mp1bench.checks import check_type as check_type
from mp1bench.checks import did_you_mean as did_you_mean
from mp1bench.config.overrides import apply_overrides, load_named_toml, parse_overrides
from mp1bench.config.spec import (
    TRAIN_VERSION,
    RunSpec,
    canonical_json,
    make_spec,
    settings_of,
    to_dict,
    training_dict,
)
from mp1bench.config.train import (
    FINAL_FIRST_EPISODE,
    ID_IF_SET,
    INFERENCE_ONLY,
    PACE_ONLY,
    PRECISIONS,
    TrainConfig,
    eval_epochs,
)

__all__ = [
    "FINAL_FIRST_EPISODE",
    "ID_IF_SET",
    "INFERENCE_ONLY",
    "PACE_ONLY",
    "PRECISIONS",
    "TRAIN_VERSION",
    "RunSpec",
    "TrainConfig",
    "apply_overrides",
    "canonical_json",
    "check_choice",
    "check_keys",
    "check_positive",
    "check_range",
    "check_type",
    "did_you_mean",
    "eval_epochs",
    "load_named_toml",
    "make_spec",
    "parse_overrides",
    "settings_of",
    "to_dict",
    "training_dict",
]

"""The efficacy benchmark's arms (``curriculum_efficacy.py``): each arm's curriculum overrides, and what an arm
means once the config's defaults (``trl_curriculum.config``) are filled in (``resolved_arm``,
``resolved_belief``), which a resumed campaign compares with what its runs recorded (``changed_keys`` names the
difference)."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

from trl_curriculum import CurriculumGRPOConfig
from trl_curriculum.config import CURRICULUM_SETTINGS, MODEL_AWARE, belief_settings

BASE_ARMS = {
    "none": {"curriculum": "none"},  # TRL's own sampler: a fresh permutation of the pool every epoch
    "uniform": {"curriculum": "uniform"},
    "naive": {"curriculum": "naive"},
    "gaussian": {"curriculum": "gaussian", "curriculum_mu0": 0.0, "curriculum_sigma": 0.3},
    "adaptive": {"curriculum": "adaptive", "curriculum_mu0": 0.0, "curriculum_sigma": 0.3, "curriculum_eta": 0.05},
    "learnability": {"curriculum": "learnability"},
    "thompson": {"curriculum": "thompson"},
    "levelup": {"curriculum": "levelup"},  # reasoning-gym's coaching rule over the levels
    # the model-aware arms with no difficulty column: what training observes, pooled over the whole pool
    "learnability-no-column": {"curriculum": "learnability", "difficulty_column": None},
    "thompson-no-column": {"curriculum": "thompson", "difficulty_column": None},
    # the per-visit decay the config's defaults now carry, named, for a campaign begun before they did
    "learnability-decay-0.5": {"curriculum": "learnability", "curriculum_posterior_decay": 0.5},
    "thompson-decay-0.5": {"curriculum": "thompson", "curriculum_posterior_decay": 0.5},
    "learnability-no-column-decay-0.5": {
        "curriculum": "learnability",
        "difficulty_column": None,
        "curriculum_posterior_decay": 0.5,
    },
    "thompson-no-column-decay-0.5": {
        "curriculum": "thompson",
        "difficulty_column": None,
        "curriculum_posterior_decay": 0.5,
    },
}


# The fields a run's curriculum is made of: an arm is its overrides on top of these fields' defaults.
CURRICULUM_FIELDS = [
    f
    for f in dataclasses.fields(CurriculumGRPOConfig)
    if f.name.startswith("curriculum") or f.name == "difficulty_column"
]


CURRICULUM_DEFAULTS = json.loads(
    json.dumps(
        {f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory() for f in CURRICULUM_FIELDS}
    )
)


def chosen_arms(setting_arms: tuple[str, ...], named: list[str] | None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The arms to train and the arms to report when ``--arms`` names ``named`` (None: the setting's own): the
    named ones are trained, in the setting's order then their own; the report keeps every arm of the setting
    beside them, so that a run of a few arms does not write the campaign's report over with theirs alone."""
    if not named:
        return setting_arms, setting_arms
    extra = tuple(a for a in dict.fromkeys(named) if a not in setting_arms)
    return tuple(a for a in setting_arms if a in named) + extra, setting_arms + extra


def resolved_arm(overrides: dict) -> dict:
    """The curriculum and every field it reads (``CURRICULUM_SETTINGS``) of a run with ``overrides``, defaults
    filled in, as JSON stores it: what an arm means, compared when a runs file is resumed."""
    config = {**CURRICULUM_DEFAULTS, **overrides}
    read = set(CURRICULUM_SETTINGS[config["curriculum"]])
    return json.loads(json.dumps({k: v for k, v in config.items() if k == "curriculum" or k in read}))


def changed_keys(then: dict, now: dict) -> list[str]:
    """The keys whose values differ between two records (one missing from either counts), sorted."""
    return sorted(k for k in set(then) | set(now) if then.get(k) != now.get(k))


def resolved_belief(arm_config: dict) -> dict | None:
    """The belief settings a model-aware arm resolves to in training (``belief_settings``: a setting left None,
    e.g. the peers' strength, becomes its curriculum's default), as JSON stores them; None for other arms. A run
    records them, so a changed per-curriculum default is refused on resume like a changed setting."""
    config = {**CURRICULUM_DEFAULTS, **arm_config}
    if config["curriculum"] not in MODEL_AWARE:
        return None
    return json.loads(json.dumps(belief_settings(SimpleNamespace(**config), config["curriculum"])))

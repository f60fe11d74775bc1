"""The efficacy benchmark's settings (``curriculum_efficacy.py``, ``--setting``): per setting its arms and
baselines, how each arm's curriculum reads the pool, the job's settings that a runs file records, and per seed
the trial every arm shares (pool, held-out scoring, starting model, reward, the column's scoring cost)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import route_task
from efficacy_arms import BASE_ARMS

from trl_curriculum.files import locked


class RouteSetting:
    """The route task trained from scratch (``route_task.py``)."""

    stem_suffix = {"balanced": "", "skewed": "_skewed", "skewed-binary": "_skewed_binary"}
    arms = ("uniform", "naive", "gaussian", "adaptive", "learnability", "thompson")
    baselines = ("uniform",)
    metric = "held-out reward (greedy)"
    default_target = {"balanced": 0.6, "skewed": 0.6, "skewed-binary": 0.4}

    def __init__(self, name: str, args):
        self.name, self.args = name, args
        self.binary = name.endswith("binary")
        self.skewed = name.startswith("skewed")
        self.tokenizer = route_task.route_tokenizer()

    def arm_overrides(self, arm: str) -> dict:
        config = dict(BASE_ARMS[arm])
        if arm in ("learnability", "thompson"):
            # the column is a pass rate over 8 samples (added by hand, so not tagged): say so
            config.update(curriculum_difficulty_scale="raw", curriculum_prior_strength=8.0)
        return config

    def training_config(self) -> dict:
        return {"max_completion_length": 4, "learning_rate": self.args.lr or 1e-4}

    def job(self) -> dict:
        a = self.args
        return {"pool": a.pool, "held_out": a.held_out, "sft_steps": a.sft_steps, "online_weight": a.online_weight}

    def prepare(self, seed: int, workdir: Path) -> dict:
        args = self.args
        candidates = route_task.route_dataset(int(args.pool * (2.5 if self.skewed else 1)), seed=1000 + seed)
        held_out = route_task.route_dataset(args.held_out, seed=5000 + seed)
        tokenizer = self.tokenizer
        warm, loss = route_task.warm_start(
            route_task.route_model(tokenizer, seed), tokenizer, candidates, args.sft_steps, seed
        )
        difficulty = route_task.pass_rate_difficulty(warm, tokenizer, candidates, seed=seed, binary=self.binary)
        note = ""
        if self.skewed:
            pool, composition = route_task.skewed_pool(candidates, difficulty, args.pool, seed)
            note = f"skewed pool {composition}; "
        else:
            pool = candidates.add_column("difficulty", difficulty)
        thirds = route_task.difficulty_thirds(held_out)

        def score(model):
            return route_task.held_out_scores(model, tokenizer, held_out, thirds, self.binary)

        start = score(warm)
        print(
            f"seed {seed}: {note}warm start loss {loss:.3f}, held-out reward {start['reward']:.3f} "
            f"(easy {start['easy_reward']:.2f}, hard {start['hard_reward']:.2f}); difficulty mean "
            f"{np.mean(pool['difficulty']):.3f}, corr. with proxy "
            f"{np.corrcoef(pool['difficulty'], pool['proxy_difficulty'])[0, 1]:.2f}",
            flush=True,
        )
        return {
            "model": lambda: route_task.clone(warm),
            "tokenizer": tokenizer,
            "pool": pool,
            "reward": route_task.make_reward(tokenizer, self.binary),
            "score": score,
            "scoring_completions": 0,  # the route column is the warm start's own estimate, not a user's scoring run
        }


class WarmSumsSetting:
    """Addition on SmolLM2-135M-Instruct after a format warm start (``sums_task.py``): everything drawn per seed."""

    stem_suffix = {"smollm2-warm": "_smollm2_warm"}
    arms = (
        "none",
        "uniform",
        "gaussian",
        "learnability",
        "learnability-no-column",
        "thompson",
        "thompson-no-column",
        "learnability-decay-0.5",
        "thompson-decay-0.5",
        "learnability-no-column-decay-0.5",
        "thompson-no-column-decay-0.5",
    )
    pilot_arms = ("none", "uniform")
    baselines = ("uniform", "none")
    model_aware_arms = tuple(a for a in arms if BASE_ARMS[a]["curriculum"] in ("learnability", "thompson"))
    # the campaign began when the belief's per-visit decay defaulted to 1 (off): its first four model-aware arms
    # keep that, so that their seeds stay paired; the -decay-0.5 arms run today's default. The decay-1 arms are
    # the earlier rule, run once every seed of the others has run (the "if the budget allows")
    campaign_decay_arms = ("learnability", "learnability-no-column", "thompson", "thompson-no-column")
    deferred_arms = campaign_decay_arms
    goal = {  # issue 25's, for a model-aware arm
        "text": "a model-aware arm reaches the target with <= 0.7x the total completions of the better baseline, "
        "its paired area gain's 95% interval above zero and >= 10 points fewer zero-spread groups, over >= 5 seeds",
        "completions_ratio": 0.7,
        "zero_spread_cut": 0.10,
        "seeds": 5,
    }
    metric = "held-out accuracy (greedy)"
    default_target = {"smollm2-warm": None}  # chosen from the pilot: see main()
    score_samples = 4

    def __init__(self, name: str, args):
        import sums_task
        from transformers import AutoTokenizer

        from trl_curriculum.pretrained import real_model_path

        self.name, self.args, self.task = name, args, sums_task
        self.model_path = real_model_path()
        self.tokenizer = AutoTokenizer.from_pretrained(self.model_path)
        self.cache = Path(args.cache) / "smollm2_warm"

    def arm_overrides(self, arm: str) -> dict:
        config = dict(BASE_ARMS[arm])  # the column is tagged as a pass rate: raw scale, its samples' worth
        if arm in self.campaign_decay_arms:
            config["curriculum_posterior_decay"] = 1.0
        return config

    def training_config(self) -> dict:
        return {"max_completion_length": self.task.COMPLETION_TOKENS, "learning_rate": self.args.lr or 1e-5}

    def job(self) -> dict:
        source = json.loads((Path(self.model_path) / "source.json").read_text())["source"]
        return {
            "pool_per_level": self.args.pool_per_level,
            "held_out_per_level": self.args.held_out_per_level,
            "levels": {str(k): list(v) for k, v in self.task.LEVELS.items()},
            "score_samples": self.score_samples,
            "completion_tokens": self.task.COMPLETION_TOKENS,
            "model": source,
        }

    def splits(self, seed: int):
        """``(pool, held_out)`` of ``seed``, without a model (the report reads the pool's levels from it): no held-out
        sum in the pool, not even with its operands swapped."""
        task, args = self.task, self.args
        held_out = task.sums_dataset(args.held_out_per_level, seed=5000 + seed)
        return task.sums_dataset(args.pool_per_level, seed=1000 + seed, exclude=task.operand_pairs(held_out)), held_out

    def prepare(self, seed: int, workdir: Path) -> dict:
        from transformers import AutoModelForCausalLM

        task, args = self.task, self.args
        pool, held_out = self.splits(seed)
        # copies of the command side by side: one at a time builds a seed's warm start and column, the others find
        # them made (the bf16 and float32 jobs share both)
        build_lock = Path(args.out) / ".locks" / f"{self.name}-seed{seed}.lock"
        with locked(build_lock):
            warm = task.format_warm_start(
                self.model_path, self.cache / f"seed{seed}" / "warm", seed, device=args.device
            )
        tokenizer = self.tokenizer

        def score(model):
            return task.held_out_scores(model, tokenizer, held_out, task.COMPLETION_TOKENS)

        model = AutoModelForCausalLM.from_pretrained(warm).to(args.device)
        start = score(model)
        del model
        if start["format"] < 0.9:
            raise SystemExit(
                f"seed {seed}: after the format warm start only {start['format']:.0%} of the greedy held-out "
                f"completions state a result within {task.COMPLETION_TOKENS} tokens: the column would measure the "
                f"format, not the skill. Delete {warm} and raise its steps."
            )
        folder = Path(args.out) / "smollm2_warm_scores" / f"seed{seed}"
        with locked(build_lock):
            scored = task.pass_rate_column(
                *(warm, pool, folder, self.score_samples, task.COMPLETION_TOKENS),
                seed=seed,
                device=args.device,
                recheck_dir=warm.parent / "recheck",
            )
        d, levels = np.asarray(scored["difficulty"]), np.asarray(scored["level"])
        by_level = ", ".join(f"{lv}: {1 - d[levels == lv].mean():.2f}" for lv in task.LEVELS)
        held = ", ".join(f"{lv}: {start[f'level{lv}_accuracy']:.2f}" for lv in task.LEVELS)
        print(
            f"seed {seed}: warm start states a result in {start['format']:.0%} of greedy held-out completions, "
            f"accuracy {start['reward']:.3f} (by level {held}); pool pass rate ({self.score_samples} samples) "
            f"by level {by_level}; never solved {(d == 1).mean():.0%}, always {(d == 0).mean():.0%}",
            flush=True,
        )
        return {
            "model": lambda: AutoModelForCausalLM.from_pretrained(warm),
            "tokenizer": tokenizer,
            "pool": scored,
            "reward": task.last_integer_reward,
            "score": score,
            "scoring_completions": len(pool) * self.score_samples,
        }


class ReasoningGymSetting:
    """reasoning-gym's ``chain_sum`` over its own levels on SmolLM2-135M-Instruct, asked in the task's own words
    (``trl_curriculum.reasoning_gym_tasks``): per seed its own pool and held-out set; every curriculum reads the
    level column (no scoring cost), reasoning-gym's own level-up rule among them."""

    stem_suffix = {"reasoning-gym": "_reasoning_gym"}
    arms = ("none", "uniform", "gaussian", "adaptive", "levelup", "learnability", "thompson")
    pilot_arms = ("none", "uniform")
    baselines = ("uniform", "none")
    metric = "held-out score (greedy, the task's verifier)"
    default_target = {"reasoning-gym": None}
    tasks = ("chain_sum:num_digits=0-3",)
    completion_tokens = 32

    def __init__(self, name: str, args):
        from transformers import AutoTokenizer

        from trl_curriculum.pretrained import real_model_path
        from trl_curriculum.reasoning_gym_tasks import TaskLevels

        self.name, self.args = name, args
        self.model_path = real_model_path()
        self.tokenizer = AutoTokenizer.from_pretrained(self.model_path)
        self.specs = [TaskLevels.parse(spec) for spec in self.tasks]

    def arm_overrides(self, arm: str) -> dict:
        config = dict(BASE_ARMS.get(arm, {"curriculum": arm}))
        if arm != "none":  # the level column as it is written (levels on [0, 1]); levelup's tasks from its column
            config.update(curriculum_difficulty_scale="raw", curriculum_task_column="task")
        return config

    def training_config(self) -> dict:
        return {"max_completion_length": self.completion_tokens, "learning_rate": self.args.lr or 1e-5}

    def job(self) -> dict:
        source = json.loads((Path(self.model_path) / "source.json").read_text())["source"]
        return {
            "tasks": list(self.tasks),
            "pool_per_level": self.args.pool_per_level,
            "held_out_per_level": self.args.held_out_per_level,
            "completion_tokens": self.completion_tokens,
            "model": source,
        }

    def splits(self, seed: int):
        """``(pool, held_out)`` of ``seed`` (``reasoning_gym_tasks.build_splits``), without a model (the report reads
        the pool's levels from it)."""
        from trl_curriculum.reasoning_gym_tasks import build_splits

        return build_splits(self.specs, self.args.pool_per_level, self.args.held_out_per_level, seed=seed)

    def prepare(self, seed: int, workdir: Path) -> dict:
        from transformers import AutoModelForCausalLM

        from trl_curriculum.reasoning_gym_tasks import held_out_scores, reasoning_gym_reward

        tokenizer = self.tokenizer
        pool, held_out = self.splits(seed)
        levels = sorted(set(held_out["level"]))

        def score(model):
            scores = held_out_scores(model, tokenizer, held_out, self.completion_tokens)
            out = {"reward": scores["all"], "success": scores["all exact"]}  # the verifiers' mean, exact answers
            for level in levels:  # named as the other settings' levels are; the verifier's mean score
                out[f"level{level}_accuracy"] = scores[f"{held_out['task'][0]} level {level}"]
            out["hard_reward"] = out[f"level{levels[-1]}_accuracy"]
            return out

        print(f"seed {seed}: {len(pool)} training and {len(held_out)} held-out problems ({', '.join(self.tasks)})")
        return {
            "model": lambda: AutoModelForCausalLM.from_pretrained(self.model_path),
            "tokenizer": tokenizer,
            "pool": pool,
            "reward": reasoning_gym_reward,
            "score": score,
            "scoring_completions": 0,
        }


SETTINGS = {
    "balanced": RouteSetting,
    "skewed": RouteSetting,
    "skewed-binary": RouteSetting,
    "smollm2-warm": WarmSumsSetting,
    "reasoning-gym": ReasoningGymSetting,
}

"""reasoning-gym's procedural tasks as TRL prompt datasets with a difficulty column, and their verifiers as rewards.

reasoning-gym (the optional extra ``reasoning-gym``) generates each task's problems from a config and grades an
answer with the task's own ``score_answer``; its curricula (``create_curriculum``) name which attributes of a
task get harder and their levels (``chain_sum``: ``num_terms`` 2..12, ``num_digits`` 1..10). A ``TaskLevels``
says, per task, which attributes move and from which level to which:

    chain_sum:num_digits=0-3                  levels 0..3 of num_digits (1..4 digits), num_terms at its default
    chain_sum:num_digits=0-3,num_terms=0-1    both move together: task level i sets each to its own start + i
                                               (capped at its own end), 4 task levels

``build_splits`` makes, per task and level, ``per_level`` problems of exactly that level (the level's own values,
reasoning-gym's ``upper_bound`` context) for the pool and, from another seed stream, for the held-out set (a
held-out question never appears in the pool). Rows: ``prompt`` (one user message in the task's own words, plus
an answer instruction with ``answer_format="tag"``), ``answer``, ``task``, ``level`` (the task's level index),
``difficulty``, the entry's ``metadata`` (JSON), and what regenerates the entry exactly (``source_seed``,
``source_index``, ``source_config``), so the reward grades with the very entry the question came from.

**One axis for several attributes and tasks**: a row's ``difficulty`` is its task level divided by the task's
last level (0 for the task's first level, 1 for its last), so every task spans [0, 1] by its own levels; tasks
are not ranked against each other (a task's hardest level is as hard as another's, on this axis).

**Rewards** (``reasoning_gym_reward``): the answer is read from the completion, then scored by the task's own
``score_answer``. How it is read depends on the row's ``answer_kind``: ``tag`` (the prompt asked for
``<answer>...</answer>``: the last complete block, up to its first closing tag), ``number`` (the oracle answer
is a number: the last number in the completion, commas allowed, and a sign where one can stand: ``5-3`` ends
in ``3``, ``= -3`` in ``-3``) or ``line`` (the completion's last lines, as many as the oracle answer spans: one
for most tasks, a grid's rows for a grid; each line's trailing spaces cut). Model output is data: reading it is
linear-time and never raises (an unreadable answer scores 0). The dataset's columns are not: a missing,
misaligned or malformed source column is refused naming the column and row. Each entry is regenerated once and
reused by its group's completions.
"""

from __future__ import annotations

import importlib.util
import json
import re
import zlib
from dataclasses import dataclass
from functools import lru_cache
from numbers import Integral

from .completions import completion_text, prompt_text

ANSWER_INSTRUCTION = "Give your final answer inside <answer></answer> tags."
ANSWER_KINDS = ("tag", "number", "line")
SOURCE_COLUMNS = ("task", "answer_kind", "source_config", "source_seed", "source_index", "source_size")
# a sign only where it can be one: not right after a word or a closing bracket ("5-3" ends in 3, not -3);
# U+2212, the typeset minus, read as "-"
_NUMBER = re.compile(r"(?:(?<![\w)\]])[-+\u2212])?\d[\d,]*(?:\.\d+)?")
_LEVEL_SPEC = re.compile(r"^(\w+)=(\d+)-(\d+)$")


def _require() -> None:
    if importlib.util.find_spec("reasoning_gym") is None:
        raise ImportError(
            "reasoning-gym tasks need the 'reasoning-gym' package, which is not installed: "
            'pip install -e ".[reasoning-gym]" (from a clone of trl-curriculum)'
        )


@dataclass(frozen=True)
class TaskLevels:
    """One task and the levels of its curriculum attributes a dataset spans: ``moves`` maps an attribute to its
    ``(first, last)`` level (inclusive); task level i sets each to ``first + i``, capped at its ``last``."""

    task: str
    moves: tuple[tuple[str, int, int], ...]

    @property
    def count(self) -> int:
        return max(last - first + 1 for _, first, last in self.moves)

    @classmethod
    def parse(cls, spec: str) -> TaskLevels:
        """``"task:attr=a-b[,attr=c-d]"`` (see the module); refused with the reason when malformed or unknown."""
        _require()
        task, _, levels = spec.partition(":")
        if not task or not levels:
            raise ValueError(f"Task spec {spec!r}: expected 'task:attribute=first-last[,attribute=first-last]'.")
        moves = []
        for part in levels.split(","):
            found = _LEVEL_SPEC.match(part.strip())
            if found is None:
                raise ValueError(f"Task spec {spec!r}: {part!r} is not 'attribute=first-last' (levels are integers).")
            name = found.group(1)
            if any(name == move[0] for move in moves):
                raise ValueError(f"Task spec {spec!r}: attribute {name!r} is given twice; give its range once.")
            moves.append((name, int(found.group(2)), int(found.group(3))))
        parsed = cls(task, tuple(moves))
        parsed.check()
        return parsed

    def check(self) -> None:
        """Refuse an unknown task or attribute, levels outside the attribute's, or two task levels that make the
        same problems, naming what it has."""
        from reasoning_gym.factory import CURRICULA, DATASETS

        if self.task not in DATASETS:
            raise ValueError(
                f"reasoning-gym has no task {self.task!r}; it has {len(DATASETS)}, e.g. {sorted(DATASETS)[:8]}."
            )
        if self.task not in CURRICULA:
            raise ValueError(f"reasoning-gym's task {self.task!r} has no curriculum: its levels are not defined.")
        attributes = _curriculum(self.task).attributes
        for name, first, last in self.moves:
            if name not in attributes:
                raise ValueError(
                    f"Task {self.task!r} has no curriculum attribute {name!r}; it has {sorted(attributes)}."
                )
            top = len(attributes[name].levels) - 1
            if first > last:
                raise ValueError(
                    f"Task {self.task!r}, attribute {name!r}: levels {first}-{last} run backwards; write "
                    f"{last}-{first} (the first level is the easiest)."
                )
            if not 0 <= first <= last <= top:
                raise ValueError(
                    f"Task {self.task!r}, attribute {name!r}: levels {first}-{last} outside 0-{top} "
                    f"(its values {attributes[name].levels})."
                )
        if not self.moves:
            raise ValueError(f"Task {self.task!r}: no attribute moves; give one, e.g. {sorted(attributes)[0]}=0-1.")
        below = None
        for level in range(self.count):  # reasoning-gym's top level of an attribute may repeat the one below it
            settings = self.config(level)
            if settings == below:
                raise ValueError(
                    f"Task {self.task!r}: task levels {level - 1} and {level} make the same problems (the same "
                    f"generator settings, {settings}), yet would get different difficulties; end the range a level "
                    "lower."
                )
            below = settings

    def config(self, level: int) -> dict:
        """The task's generator settings at task level ``level``: each moving attribute at its own level, the
        others at their default, every range attribute at that level's own value (reasoning-gym's upper bound)."""
        from reasoning_gym.coaching.base_curriculum import DefaultCurriculumContext, RangeAttributeMode

        curriculum = _curriculum(self.task)
        for name, first, last in self.moves:
            curriculum.set_attr_level(name, min(first + level, last))
        config = curriculum.generate_configuration(
            context=DefaultCurriculumContext(mode=RangeAttributeMode.UPPER_BOUND)
        )
        return {k: v for k, v in vars(config).items() if k not in ("seed", "size")}


def _curriculum(task: str):
    from reasoning_gym.factory import create_curriculum

    return create_curriculum(task)  # a fresh one: levels are set on it


def _stream_seed(seed: int, *parts) -> int:
    """A seed for one (task, level, split) stream, stable across Python runs (no ``hash()``)."""
    return zlib.crc32(json.dumps([seed, *parts]).encode()) & 0x7FFFFFFF


@lru_cache(maxsize=256)
def _generator(task: str, config_json: str, seed: int, size: int):
    from reasoning_gym import create_dataset

    return create_dataset(task, seed=seed, size=size, **json.loads(config_json))


@lru_cache(maxsize=4096)  # a group's completions share their prompt's entry; some tasks take seconds to make one
def _entry(task: str, config_json: str, seed: int, size: int, index: int) -> dict:
    """Entry ``index`` of the task's dataset from its stored settings, or a ValueError naming the task and settings
    when reasoning-gym cannot make it from them (settings that do not survive JSON, a level its generator
    refuses)."""
    try:
        return _generator(task, config_json, seed, size)[index]
    except Exception as error:  # noqa: BLE001 - reasoning-gym's own failure, named with what was asked of it
        raise ValueError(
            f"reasoning-gym could not make task {task!r}'s problem {index} (seed {seed}) from the settings this "
            f"adapter stores for it, {config_json[:300]}: {type(error).__name__}: {error}. The task or this level "
            "of it cannot be used here."
        ) from error


def _stored(task: str, level: int, settings: dict) -> str:
    """A level's generator settings as the rows store them (JSON), or a ValueError naming what JSON cannot hold."""
    try:
        return json.dumps(settings, sort_keys=True)
    except TypeError as error:
        plain = str | int | float | bool | list | dict | None
        kinds = sorted({type(v).__name__ for v in settings.values() if not isinstance(v, plain)})
        raise ValueError(
            f"Task {task!r} level {level}: its generator settings hold values JSON cannot store ({kinds}: "
            f"{error}); the rows regenerate each problem from stored settings, so this task cannot be used here."
        ) from error


def answer_kind(answer: str, answer_format: str) -> str:
    """How a row's answer is read from a completion: ``tag`` when the prompt asks for an answer block, else
    ``number`` when the oracle answer is one, else ``line``."""
    if answer_format == "tag":
        return "tag"
    return "number" if re.fullmatch(r"\s*[-+]?\d[\d,]*(?:\.\d+)?\s*", answer) else "line"


def build_splits(
    tasks: list[TaskLevels], per_level: int, held_out_per_level: int, seed: int = 0, answer_format: str = "plain"
):
    """``(pool, held_out)`` Datasets over every task's levels (see the module); deterministic in ``seed``."""
    _require()
    from datasets import Dataset

    if answer_format not in ("plain", "tag"):
        raise ValueError(f"answer_format must be 'plain' or 'tag', got {answer_format!r}.")
    for name, value, least in (
        ("per_level", per_level, 1),
        ("held_out_per_level", held_out_per_level, 0),
        ("seed", seed, None),
    ):
        if isinstance(value, bool) or not isinstance(value, Integral) or (least is not None and value < least):
            wanted = "an integer" if least is None else f"an integer >= {least}"
            raise ValueError(f"build_splits: {name} must be {wanted}, got {value!r}.")
    per_level, held_out_per_level, seed = int(per_level), int(held_out_per_level), int(seed)
    if not tasks:
        raise ValueError("build_splits needs at least one task, e.g. [TaskLevels.parse('chain_sum:num_digits=0-3')].")
    for spec in tasks:
        if not isinstance(spec, TaskLevels):
            raise TypeError(f"build_splits: tasks must be TaskLevels (TaskLevels.parse(spec)), got {spec!r:.80}.")
        spec.check()  # one built by hand is held to what parse() holds a spec to
    named = [spec.task for spec in tasks]
    twice = sorted({task for task in named if named.count(task) > 1})
    if twice:
        raise ValueError(
            f"Task(s) {twice} named more than once: each task's levels are one axis (one spec per task; several "
            "moving attributes go in that spec, e.g. chain_sum:num_digits=0-2,num_terms=0-1)."
        )
    splits: dict[str, list[dict]] = {"held_out": [], "pool": []}
    for spec in tasks:
        last = max(spec.count - 1, 1)
        for level in range(spec.count):
            config = _stored(spec.task, level, spec.config(level))
            held_questions: set[str] = set()
            for split, wanted in (("held_out", held_out_per_level), ("pool", per_level)):
                source_seed = _stream_seed(seed, spec.task, level, split)
                made, index, size, seen = [], 0, max(4 * wanted, 16), set(held_questions)
                while len(made) < wanted:
                    if index >= size:  # a level with few distinct problems: ask for more of the same stream
                        size *= 4
                        if size > 1 << 20:
                            raise ValueError(
                                f"Task {spec.task!r} level {level} has fewer than {wanted} distinct problems apart "
                                f"from the held-out set ({len(made)} found in {index} drawn): lower per_level or "
                                "held_out_per_level."
                            )
                    entry = _entry(spec.task, config, source_seed, size, index)
                    question = entry["question"]
                    if question in seen:  # a held-out question, or a repeat within the split
                        index += 1
                        continue
                    seen.add(question)
                    made.append(
                        {
                            "question": question,
                            "answer": str(entry["answer"]),
                            "metadata": json.dumps(entry.get("metadata", {}), default=str, sort_keys=True),
                            "source_seed": source_seed,
                            "source_index": index,
                            "source_size": size,
                        }
                    )
                    index += 1
                if split == "held_out":
                    held_questions = {row["question"] for row in made}
                for row in made:
                    content = row.pop("question")
                    if answer_format == "tag":
                        content = f"{content}\n{ANSWER_INSTRUCTION}"
                    splits[split].append(
                        {
                            "prompt": [{"role": "user", "content": content}],
                            **row,
                            "task": spec.task,
                            "level": level,
                            "difficulty": level / last if spec.count > 1 else 0.0,
                            "answer_kind": answer_kind(row["answer"], answer_format),
                            "source_config": config,
                        }
                    )
    return Dataset.from_list(splits["pool"]), Dataset.from_list(splits["held_out"])


def read_answer(text: str, kind: str, lines: int = 1) -> str | None:
    """The answer a completion gives, read as ``kind`` says (``tag``, ``number``, or ``line``: its last ``lines``
    lines once trailing blank lines are cut, each line's trailing spaces cut and the block stripped; see the
    module); None when it gives none. Linear-time, never raises."""
    if not isinstance(text, str):
        return None
    if kind == "tag":  # the last opening tag that is closed, up to its first closing tag
        close = text.rfind("</answer>")
        start = text.rfind("<answer>", 0, close) if close >= 0 else -1
        if start < 0:
            return None
        start += len("<answer>")
        return text[start : text.find("</answer>", start)].strip() or None
    if kind == "number":
        found = None
        for found in _NUMBER.finditer(text):
            pass
        return None if found is None else found.group(0).replace("\u2212", "-")
    block = "\n".join(line.rstrip() for line in text.rstrip().splitlines()[-lines:]).strip()
    return block or None


def _answer_lines(answer) -> int:
    """How many lines an oracle answer spans (its blank lines inside included; at least 1): how many of a
    completion's last lines a ``line`` answer is read from."""
    return max(1, len(str(answer).strip().splitlines()))


def _source_rows(completions, columns: dict) -> list[tuple]:
    """Each completion's source (task, kind, settings, seed, index, size), checked: a column that is missing, is
    not one value per completion, or holds a value that cannot name an entry is refused, naming column and row."""
    missing = [name for name in SOURCE_COLUMNS if columns.get(name) is None]
    if missing:
        raise ValueError(
            f"reasoning_gym_reward needs the dataset's columns {list(SOURCE_COLUMNS)} (build_splits writes them); "
            f"{missing} missing."
        )
    for name in SOURCE_COLUMNS:
        values = columns[name]
        if isinstance(values, str | bytes) or not hasattr(values, "__len__"):
            raise ValueError(
                f"reasoning_gym_reward: column {name!r} must hold one value per completion, got "
                f"{type(values).__name__} {str(values)[:80]!r}."
            )
        if len(values) != len(completions):
            raise ValueError(
                f"reasoning_gym_reward: column {name!r} has {len(values)} values for {len(completions)} completions."
            )
    from reasoning_gym.factory import DATASETS

    rows = []
    for row, (task, kind, config, seed, index, size) in enumerate(zip(*(columns[n] for n in SOURCE_COLUMNS))):
        if not isinstance(task, str) or task not in DATASETS:
            raise _bad_value("task", row, task, "expected a reasoning-gym task name")
        if kind not in ANSWER_KINDS:
            raise _bad_value("answer_kind", row, kind, f"expected one of {list(ANSWER_KINDS)}")
        for name, value in (("source_seed", seed), ("source_index", index), ("source_size", size)):
            if isinstance(value, bool) or not isinstance(value, Integral) or value < 0:
                raise _bad_value(name, row, value, "expected an integer >= 0")
        if index >= size:
            raise _bad_value("source_index", row, index, f"expected an index below the row's source_size {size}")
        if not isinstance(config, str) or not isinstance(_settings(config), dict):
            raise _bad_value("source_config", row, str(config)[:80], "expected generator settings as a JSON object")
        rows.append((task, kind, config, int(seed), int(index), int(size)))
    return rows


def _bad_value(column: str, row: int, value, wanted: str) -> ValueError:
    return ValueError(f"reasoning_gym_reward: column {column!r}, row {row}: {wanted}, got {value!r}.")


@lru_cache(maxsize=256)
def _settings(config: str) -> dict | None:
    """A row's stored generator settings, or None when they are not JSON."""
    try:
        return json.loads(config)
    except json.JSONDecodeError:
        return None


def reasoning_gym_reward(
    completions,
    task=None,
    answer_kind=None,
    source_config=None,
    source_seed=None,
    source_index=None,
    source_size=None,
    prompts=None,
    **kwargs,
) -> list[float]:
    """The task's own verifier on the answer each completion gives (``read_answer``), with the entry the
    question was generated as (regenerated from its source columns, once per entry): a TRL reward function
    (``--reward_funcs trl_curriculum.reasoning_gym_tasks.reasoning_gym_reward``). An unreadable answer, or a
    verifier that fails on it, scores 0; nothing the model writes raises. The source columns are data: one that
    is missing, misaligned or malformed raises a ValueError naming it (``_source_rows``), and so does a row whose
    columns regenerate a problem its prompt (``prompts``, which TRL passes) does not ask."""
    _require()
    columns = dict(zip(SOURCE_COLUMNS, (task, answer_kind, source_config, source_seed, source_index, source_size)))
    sources = _source_rows(completions, columns)
    if prompts is not None and len(prompts) != len(completions):
        raise ValueError(f"reasoning_gym_reward: {len(prompts)} prompts for {len(completions)} completions.")
    rewards = []
    for row, (completion, (name, kind, config, seed, index, size)) in enumerate(zip(completions, sources)):
        try:
            entry = _entry(name, config, seed, size, index)
        except ValueError as error:
            raise ValueError(f"reasoning_gym_reward: row {row}'s source columns: {error}") from None
        if prompts is not None and entry["question"] not in prompt_text(prompts[row]):
            raise ValueError(
                f"reasoning_gym_reward: row {row}: its source columns regenerate a problem its prompt does not ask "
                f"({entry['question'][:80]!r}): the prompts and the source columns are misaligned (shuffled, "
                "edited or joined apart); grade each prompt with the columns build_splits wrote for it."
            )
        lines = _answer_lines(entry["answer"]) if kind == "line" else 1
        given = read_answer(completion_text(completion), kind, lines)
        if given is None:
            rewards.append(0.0)
            continue
        try:
            score = float(_generator(name, config, seed, size).score_answer(given, entry))
        except Exception:  # noqa: BLE001 - a verifier choking on model output is a wrong answer, not a crash
            score = 0.0
        rewards.append(score if score == score else 0.0)  # NaN-safe
    return rewards


def held_out_scores(model, tokenizer, dataset, max_new_tokens: int, batch_size: int = 32) -> dict[str, float]:
    """Greedy completions on ``dataset`` (a split ``build_splits`` made), scored by the tasks' verifiers: ``all``
    and each ``<task> level <level>`` is the mean score (the verifiers' partial credit included), the same keys
    ending in `` exact`` the share of completions the verifier scores 1 (exact answers)."""
    import torch

    chats = [tokenizer.apply_chat_template(p, add_generation_prompt=True, tokenize=False) for p in dataset["prompt"]]
    side, tokenizer.padding_side = tokenizer.padding_side, "left"
    was_training, texts = model.training, []
    model.eval()
    try:
        with torch.no_grad():
            for start in range(0, len(chats), batch_size):
                enc = tokenizer(chats[start : start + batch_size], return_tensors="pt", padding=True)
                out = model.generate(
                    **enc.to(model.device),
                    max_new_tokens=max_new_tokens,
                    do_sample=False,
                    pad_token_id=tokenizer.pad_token_id,
                )
                texts += tokenizer.batch_decode(out[:, enc["input_ids"].shape[1] :], skip_special_tokens=True)
    finally:
        tokenizer.padding_side = side
        model.train(was_training)
    return scores_by_level(texts, dataset)


def scores_by_level(completions: list[str], dataset) -> dict[str, float]:
    """``held_out_scores``' figures for ``completions``, one per row of ``dataset``, in its order."""
    import numpy as np

    columns = {k: dataset[k] for k in dataset.column_names if k != "prompt"}
    scores = np.asarray(reasoning_gym_reward(completions, prompts=dataset["prompt"], **columns))
    keys = np.asarray([f"{t} level {lv}" for t, lv in zip(dataset["task"], dataset["level"])])
    out = {}
    for key in ["all", *dict.fromkeys(keys)]:
        chosen = scores if key == "all" else scores[keys == key]
        out[key], out[f"{key} exact"] = float(chosen.mean()), float((chosen >= 1.0).mean())
    return out

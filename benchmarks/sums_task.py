"""The real-model efficacy setting: addition asked in words of a real pretrained LM, SmolLM2-135M-Instruct.

    user: "What is 48 + 7?"   ->   assistant: "48 + 7 = 55."   (reward 1: the last integer is the sum)

Per seed, everything a practitioner's run would differ in is drawn anew: the pool, the held-out set, the format
warm start and the difficulty column scored on it.

- **Format warm start** (``format_warm_start``): the untrained model is chatty and often runs out of tokens
  before it states a result, so a pass rate scored on it measures the format more than the skill, and GRPO
  teaches that format on every level at once in its first steps. A short SFT on the one-digit sums written
  "a + b = c." (none of them in the pool or held-out set, whose levels start at two digits) teaches the format
  alone, as the paper's SFT stage comes before its RL; ``format_rate`` checks that the greedy completions state
  a result within the token budget.
- **Pool and held-out set** (``sums_dataset``): levels 0-4 are 2+1, 2+2, 3+2, 3+3 and 4+4 digits (after the
  warm start: a mostly solved block, a frontier, and a block out of reach in the budget). No held-out sum is in
  the pool, with its operands in either order.
- **Column**: ``trl-curriculum score --method pass-rate`` on the warm-started model with the training reward,
  as a user gets it (``pass_rate_column``).

Reward: ``trl_curriculum.arithmetic.last_integer_reward``, binary: 1 when the completion's last integer equals the
answer (free text is read as it comes; nothing asks for a bare number).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import torch
from datasets import Dataset, load_dataset
from tied_process import run_tied

from trl_curriculum.arithmetic import last_integer, last_integer_reward
from trl_curriculum.completions import completion_text
from trl_curriculum.files import write_atomic
from trl_curriculum.offline import save_folder

# (digits of a, digits of b) per level
LEVELS = {0: (2, 1), 1: (2, 2), 2: (3, 2), 3: (3, 3), 4: (4, 4)}
# "4923 + 9208 = 14131." and the end-of-turn token are 19 tokens: the budget leaves the hardest level room
COMPLETION_TOKENS = 24


def _operand(rng, digits: int) -> int:
    low = 0 if digits == 1 else 10 ** (digits - 1)
    return int(rng.integers(low, 10**digits))


def _question(a: int, b: int) -> str:
    return f"What is {a} + {b}?"


def sums_dataset(per_level: int, seed: int, exclude: set[tuple[int, int]] | None = None) -> Dataset:
    """``per_level`` distinct problems of each level: rows ``{"prompt" (one user message), "answer", "level",
    "operands"}``, shuffled.

    ``exclude``: operand pairs (``operand_pairs`` of another set) to leave out in either order, so a pool never
    holds a held-out sum, not even with its operands swapped.
    """
    rng = np.random.default_rng(seed)
    rows, seen = [], set(exclude or ())
    for level, (da, db) in LEVELS.items():
        made = 0
        while made < per_level:
            a, b = _operand(rng, da), _operand(rng, db)
            pair = (min(a, b), max(a, b))
            if pair in seen:
                continue
            seen.add(pair)
            rows.append(
                {
                    "prompt": [{"role": "user", "content": _question(a, b)}],
                    "answer": str(a + b),
                    "level": level,
                    "operands": [a, b],
                }
            )
            made += 1
    order = rng.permutation(len(rows))
    return Dataset.from_list([rows[i] for i in order])


def operand_pairs(dataset: Dataset) -> set[tuple[int, int]]:
    """The unordered operand pairs of a set (what ``sums_dataset(exclude=...)`` leaves out)."""
    return {(min(a, b), max(a, b)) for a, b in dataset["operands"]}


def warm_start_examples() -> list[tuple[str, str]]:
    """The format warm start's 100 examples: every one-digit sum, as ``(question, "a + b = c.")``."""
    return [(_question(a, b), f"{a} + {b} = {a + b}.") for a in range(10) for b in range(10)]


def format_warm_start(
    model_path, out_dir, seed: int, steps: int = 16, lr: float = 3e-5, batch_size: int = 16, device: str = "cpu"
) -> Path:
    """SFT of the model at ``model_path`` on ``warm_start_examples`` (loss on the answer and the end of turn),
    saved to ``out_dir`` as a plain folder (atomically). A folder there is reused only when its
    ``warm_start.json`` records the same source, seed and settings; another is refused, naming the difference."""
    from transformers import AutoModelForCausalLM, AutoTokenizer

    out_dir = Path(out_dir)
    record = {"source": str(Path(model_path).resolve()), "seed": seed, "steps": steps, "lr": lr, "batch": batch_size}
    marker = out_dir / "warm_start.json"
    if out_dir.exists():
        saved = json.loads(marker.read_text()) if marker.exists() else None
        if saved != record:
            raise SystemExit(
                f"{out_dir} holds another warm start ({saved}; this run needs {record}). Delete it to rebuild."
            )
        return out_dir
    torch.manual_seed(seed)
    tokenizer = AutoTokenizer.from_pretrained(model_path)
    model = AutoModelForCausalLM.from_pretrained(model_path).to(device)
    ids, labels = [], []
    for question, answer in warm_start_examples():
        prompt = tokenizer.apply_chat_template(
            [{"role": "user", "content": question}], add_generation_prompt=True, tokenize=False
        )
        p = tokenizer(prompt, add_special_tokens=False)["input_ids"]
        a = tokenizer(answer + tokenizer.eos_token, add_special_tokens=False)["input_ids"]
        ids.append(p + a)
        labels.append([-100] * len(p) + a)
    width = max(map(len, ids))
    pad = tokenizer.pad_token_id
    input_ids = torch.tensor([s + [pad] * (width - len(s)) for s in ids], device=device)
    label_ids = torch.tensor([s + [-100] * (width - len(s)) for s in labels], device=device)
    mask = torch.tensor([[1] * len(s) + [0] * (width - len(s)) for s in ids], device=device)
    generator = torch.Generator().manual_seed(seed)
    optimizer = torch.optim.AdamW(model.parameters(), lr=lr)
    model.train()
    for _ in range(steps):
        batch = torch.randperm(len(ids), generator=generator)[:batch_size].to(device)
        loss = model(input_ids=input_ids[batch], attention_mask=mask[batch], labels=label_ids[batch]).loss
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    model.to("cpu")
    # the folder is reused by what it was built from (warm_start.json); its final loss is a fact about it
    files = {"warm_start.json": json.dumps(record), "warm_start_loss.json": json.dumps({"loss": loss.item()})}
    return save_folder(out_dir, model, tokenizer, files=files)


def pass_rate_column(
    model_path,
    pool: Dataset,
    workdir,
    samples: int,
    max_new_tokens: int,
    seed: int = 0,
    device: str = "cpu",
    recheck_dir=None,
):
    """The pool's difficulty as a user gets it: ``trl-curriculum score --method pass-rate`` with the same model
    and reward, run as the command (its progress file makes a rerun resume). Returns the scored pool, loaded the
    way TRL's scripts load ``--dataset_name`` (its difficulty column tagged as a pass rate).

    A column already in ``workdir`` that a model with other bits scored (the same warm start rebuilt on another
    machine, whose float rounding differs: the scorer refuses its progress file by the weights' fingerprint) is
    kept only if scoring it again here, into ``recheck_dir``, gives every row the same pass rate; otherwise the
    run stops, naming the rows that differ."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    source = write_atomic(workdir / "pool.jsonl", "".join(json.dumps(row) + "\n" for row in pool))
    committed = workdir / "scored"
    scored_with = _scoring_model_weights(committed)
    if scored_with is not None and recheck_dir is not None:
        now = _model_weights(model_path)
        if now != scored_with:
            again = Path(recheck_dir) / "scored"
            print(
                f"{committed} was scored by a model with other bits (weights {scored_with}; {model_path} is {now}): "
                f"scoring it again with this one into {again} to check that it describes this model",
                flush=True,
            )
            _score(model_path, source, again, samples, max_new_tokens, seed, device)
            before = load_dataset(str(committed / "data"), split="train")["difficulty"]
            after = load_dataset(str(again / "data"), split="train")["difficulty"]
            differ = [i for i, (a, b) in enumerate(zip(before, after)) if a != b]
            if differ or len(before) != len(after):
                shown = ", ".join(f"row {i}: {before[i]} there, {after[i]} here" for i in differ[:5])
                raise SystemExit(
                    f"{committed}: the model at {model_path} scores {len(differ)} of {len(after)} rows differently "
                    f"from the one that scored this column ({shown}): it is not the model the committed runs "
                    "started from. Delete the column and this seed's runs to run them again with it."
                )
            print(f"  every one of the {len(after)} rows scores the same: the committed column is kept", flush=True)
            return _loaded_column(committed, pool)
    _score(model_path, source, committed, samples, max_new_tokens, seed, device)
    return _loaded_column(committed, pool)


def _score(model_path, source: Path, out: Path, samples: int, max_new_tokens: int, seed: int, device: str) -> None:
    command = [
        *(sys.executable, "-m", "trl_curriculum.cli", "score", "--method", "pass-rate"),
        *("--model", str(model_path), "--dataset", str(source), "--out", str(out)),
        *("--reward_funcs", "trl_curriculum.arithmetic.last_integer_reward"),
        *("--num_samples", str(samples), "--max_new_tokens", str(max_new_tokens), "--batch_size", "8"),
        *("--seed", str(seed), "--device", device),
    ]
    run_tied(command, env={**os.environ, "HF_HUB_OFFLINE": "1"})


def _model_weights(model_path) -> str:
    """The fingerprint the scorer records for the model at ``model_path`` (its weights by content)."""
    from transformers import AutoModelForCausalLM

    from trl_curriculum.fingerprint import model_fingerprint

    return model_fingerprint(AutoModelForCausalLM.from_pretrained(model_path))


def _scoring_model_weights(scored: Path) -> str | None:
    """The weights' fingerprint a finished scoring in ``scored`` recorded (None: no finished scoring there)."""
    progress = scored / "pass_rate_progress.jsonl"
    if not (scored / "data").is_dir() or not progress.is_file():
        return None
    with open(progress, encoding="utf-8") as f:
        try:
            header = json.loads(f.readline())
        except json.JSONDecodeError:
            return None  # the scorer names a malformed progress file itself
    job = header.get("job") if isinstance(header, dict) else None
    return job.get("model_weights") if isinstance(job, dict) else None


def _loaded_column(scored: Path, pool: Dataset) -> Dataset:
    column = load_dataset(str(scored / "data"), split="train")  # what TRL's --dataset_name reads
    if column["answer"] != pool["answer"]:
        raise RuntimeError(f"The scored dataset's rows ({scored}) are not the pool's, in order.")
    return column


@torch.no_grad()
def greedy_answers(model, tokenizer, dataset: Dataset, max_new_tokens: int, batch_size: int = 64) -> list[str]:
    was_training = model.training
    model.eval()
    side, tokenizer.padding_side = tokenizer.padding_side, "left"
    texts = []
    prompts = [tokenizer.apply_chat_template(p, add_generation_prompt=True, tokenize=False) for p in dataset["prompt"]]
    for start in range(0, len(prompts), batch_size):
        enc = tokenizer(
            prompts[start : start + batch_size], return_tensors="pt", padding=True, add_special_tokens=False
        )
        out = model.generate(
            **enc.to(model.device),
            max_new_tokens=max_new_tokens,
            do_sample=False,
            temperature=None,
            top_k=None,
            top_p=None,
            pad_token_id=tokenizer.pad_token_id,
        )
        texts += tokenizer.batch_decode(out[:, enc["input_ids"].shape[1] :], skip_special_tokens=True)
    tokenizer.padding_side = side
    model.train(was_training)
    return texts


def format_rate(texts: list[str]) -> float:
    """Share of completions that state a result: an "=" followed by an integer (the warm start's format)."""
    stated = [last_integer(t.rpartition("=")[2]) is not None for t in texts]
    return float(np.mean(stated)) if stated else float("nan")


def held_out_scores(model, tokenizer, dataset: Dataset, max_new_tokens: int) -> dict:
    """Greedy accuracy on the held-out set, overall (``reward``: the binary reward's mean) and per level, and the
    share of completions that state a result (``format``)."""
    texts = greedy_answers(model, tokenizer, dataset, max_new_tokens)
    correct = np.array(last_integer_reward([completion_text(t) for t in texts], list(dataset["answer"])))
    levels = np.array(dataset["level"])
    scores = {"reward": float(correct.mean()), "success": float(correct.mean()), "format": format_rate(texts)}
    for level in LEVELS:
        scores[f"level{level}_accuracy"] = float(correct[levels == level].mean())
    scores["hard_reward"] = scores[f"level{max(LEVELS)}_accuracy"]
    return scores

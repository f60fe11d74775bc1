"""The efficacy benchmark: its --quick smoke run (CI) runs every arm and writes its table and plot; its runs file
is resumed only for the same job and the same arms."""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

ROOT = Path(__file__).parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import efficacy_arms  # noqa: E402
import efficacy_runs  # noqa: E402
import efficacy_settings  # noqa: E402

from trl_curriculum import config  # noqa: E402


def test_curriculum_efficacy_quick(tmp_path):
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "curriculum_efficacy.py"), "--quick", "--out", str(tmp_path)],
        cwd=ROOT,
        env={**os.environ, "HF_HUB_OFFLINE": "1"},
        capture_output=True,
        text=True,
        timeout=1200,  # ~30 s here; machines differ up to 8x
    )
    assert result.returncode == 0, result.stderr[-3000:]
    table = (tmp_path / "curriculum_efficacy_quick_fp32.md").read_text()
    for arm in ("uniform", "naive", "gaussian", "adaptive", "learnability", "thompson"):
        assert f"| {arm} | " in table
    report = json.loads((tmp_path / "curriculum_efficacy_quick_fp32.json").read_text())
    assert len(report["runs"]) == 6 and all(len(run["curve"]) == 4 for run in report["runs"])  # steps 0, 4, 8, 12
    assert all(0.0 <= run["frac_reward_zero_std"] <= 1.0 for run in report["runs"])
    assert (tmp_path / "curriculum_efficacy_quick_fp32.png").stat().st_size > 10000


def test_the_runs_file_is_resumed_only_for_the_same_job_and_arm_settings(tmp_path):
    path, job = tmp_path / "runs.jsonl", {"setting": "smollm2-warm", "steps": 40}
    arms = {"thompson": {"curriculum": "thompson", "curriculum_prior_strength": 2.0}}
    assert efficacy_runs.finished_runs(path, job, arms.get) == []  # a new file, headed by the job
    with open(path, "a") as f:
        f.write(json.dumps({"arm": "thompson", "arm_config": arms["thompson"], "seed": 0}) + "\n")
    assert [r["seed"] for r in efficacy_runs.finished_runs(path, job, arms.get)] == [0]
    with pytest.raises(SystemExit, match="differs in \\['steps'\\]"):
        efficacy_runs.finished_runs(path, {**job, "steps": 50}, arms.get)
    changed = {"thompson": {"curriculum": "thompson", "curriculum_prior_strength": 3.0}}
    with pytest.raises(SystemExit, match="arm 'thompson' \\(seed 0\\) run with .*2.0.* now .*3.0"):
        efficacy_runs.finished_runs(path, job, changed.get)


def test_a_torn_last_run_is_cut_off_and_no_run_counts_twice(tmp_path):
    from trl_curriculum.files import append_line

    path, job = tmp_path / "runs.jsonl", {"setting": "smollm2-warm", "steps": 100}
    arms = {"uniform": {"curriculum": "uniform"}}
    efficacy_runs.finished_runs(path, job, arms.get)
    append_line(path, json.dumps({"arm": "uniform", "arm_config": arms["uniform"], "seed": 0}))
    with open(path, "a") as f:
        f.write('{"arm": "uniform", "arm_config": {"curr')  # killed while the next run was written
    being_written = path.read_bytes()  # a report beside a running campaign: reads the finished lines, cuts nothing
    assert [r["seed"] for r in efficacy_runs.finished_runs(path, job, arms.get, read_only=True)] == [0]
    assert path.read_bytes() == being_written
    assert efficacy_runs.finished_runs(tmp_path / "none-yet.jsonl", job, arms.get, read_only=True) == []
    assert not (tmp_path / "none-yet.jsonl").exists()
    assert [r["seed"] for r in efficacy_runs.finished_runs(path, job, arms.get)] == [0]
    append_line(path, json.dumps({"arm": "uniform", "arm_config": arms["uniform"], "seed": 1}))
    append_line(path, json.dumps({"arm": "uniform", "arm_config": arms["uniform"], "seed": 1}))  # twice
    assert [r["seed"] for r in efficacy_runs.finished_runs(path, job, arms.get)] == [0, 1]
    assert all(json.loads(line) for line in path.read_text().splitlines())  # no run glued to a fragment
    path.write_text("")  # an empty file: a new job
    assert efficacy_runs.finished_runs(path, job, arms.get) == [] and json.loads(path.read_text()) == {"job": job}
    path.write_text("not a header\n")
    with pytest.raises(SystemExit, match="line 1: expected the job record"):
        efficacy_runs.finished_runs(path, job, arms.get)


def test_copies_side_by_side_share_the_runs_and_a_dead_copy_s_run_is_taken_over(tmp_path):
    from trl_curriculum.files import locked

    order = [(0, "none"), (0, "uniform"), (1, "none"), (1, "uniform")]
    runs = [{"arm": "uniform", "seed": 1}]  # finished by another copy after this one read the runs file
    # another process trains (0, uniform): passed over while it lives, taken over once it is killed
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; d = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
         "fcntl.flock(d, fcntl.LOCK_EX); print('held', flush=True); time.sleep(60)", str(tmp_path / "uniform-0.lock")],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        claimed = []
        for arm, seed, finished in efficacy_runs.claimed_runs(order, tmp_path, lambda: runs):
            assert finished is runs
            with locked(tmp_path / f"{arm}-{seed}.lock", wait=False) as other:
                assert not other  # held while it trains: a second copy reaching it now passes it over
            claimed.append((seed, arm))
            if (seed, arm) == (1, "none"):
                holder.kill()  # the other copy dies mid-run
                holder.wait()
        assert claimed == [(0, "none"), (1, "none"), (0, "uniform")]
    finally:
        holder.kill()
        holder.wait()
    # a passed-over run its copy finishes meanwhile is waited for, then skipped
    with locked(tmp_path / "none-0.lock"):
        claims = efficacy_runs.claimed_runs(order[:2], tmp_path, lambda: runs)
        assert next(claims)[:2] == ("uniform", 0)
        runs.append({"arm": "none", "seed": 0})
    assert list(claims) == []
    # no lock folder (the smoke run keeps no runs file): every unfinished run, in order
    assert [(s, a) for a, s, _ in efficacy_runs.claimed_runs(order, None, lambda: runs[:1])] == order[:3]


def test_a_finished_run_is_recorded_after_a_torn_line_and_only_from_its_seed_s_start(tmp_path):
    path, lock, job = tmp_path / "runs.jsonl", tmp_path / "runs.lock", {"setting": "smollm2-warm"}
    arms = {arm: {"curriculum": arm} for arm in ("none", "uniform", "thompson")}
    start = {"step": 0, "reward": 0.26}

    def run(arm, first=start):
        return {"arm": arm, "arm_config": arms[arm], "seed": 0, "curve": [first, {"step": 10, "reward": 0.4}]}

    efficacy_runs.finished_runs(path, job, arms.get)
    with open(path, "a") as f:
        f.write('{"arm": "none", "se')  # another copy killed while it wrote its line
    assert efficacy_runs.record_run(path, lock, job, arms.get, run("uniform"))
    assert [r["arm"] for r in efficacy_runs.finished_runs(path, job, arms.get)] == ["uniform"]
    assert all(json.loads(line) for line in path.read_text().splitlines())  # nothing glued to the fragment
    assert not efficacy_runs.record_run(path, lock, job, arms.get, run("uniform"))  # held already: not twice
    # two copies started the seed's arms at once: the second to finish is checked against the first
    with pytest.raises(SystemExit, match="not the same starting model"):
        efficacy_runs.record_run(path, lock, job, arms.get, run("thompson", {"step": 0, "reward": 0.3}))
    assert len(path.read_text().splitlines()) == 2


def test_paired_intervals_and_the_seed_count_by_hand():
    stats_module = pytest.importorskip("efficacy_stats")
    mean, low, high = stats_module.t_interval([0.1, 0.2, 0.3])
    half = 4.302652729911275 * 0.1 / 3**0.5  # t(0.975, 2) * sd / sqrt(n)
    assert (mean, low, high) == pytest.approx((0.2, 0.2 - half, 0.2 + half))
    assert stats_module.t_interval([0.1]) is None and stats_module.interval_cell([None, 0.1]) == "n/a"
    # 80% power for a 0.05 effect at sd 0.065: the t approximation gives 16 (z alone would say 14)
    assert stats_module.seeds_for_effect(0.065, 0.05) == 16
    assert stats_module.detectable_effect(0.065, 16) <= 0.05 < stats_module.detectable_effect(0.065, 15)


def test_group_statistics_split_zero_spread_groups_by_kind_and_half():
    efficacy = pytest.importorskip("curriculum_efficacy")
    calls = [
        [{"row": 0, "rewards": [1.0, 1.0]}, {"row": 1, "rewards": [0.0, 0.0]}],
        [{"row": 0, "rewards": [1.0, 0.0]}, {"row": 2, "rewards": [0.0, 1.0]}],
    ]
    stats = efficacy.group_statistics(calls)
    assert stats["all_correct_first"] == 0.5 and stats["all_wrong_first"] == 0.5 and stats["zero_spread_first"] == 1
    assert stats["zero_spread_second"] == 0 and stats["distinct_prompts"] == 3
    assert stats["repicked_solved_share"] == 0.25  # row 0 drawn again after 2 of 2


def route_trial(tmp_path):
    efficacy = pytest.importorskip("curriculum_efficacy")
    # float32: bf16 autocast on a CPU without native bfloat16 trains this model ~10x slower
    args = argparse.Namespace(
        pool=40, held_out=40, sft_steps=120, lr=None, online_weight=0.0, steps=12, eval_every=4,
        prompts_per_step=8, generations=8, device="cpu", bf16=False,
    )  # fmt: skip
    setting = efficacy_settings.SETTINGS["balanced"]("balanced", args)
    return efficacy, args, setting, setting.prepare(0, tmp_path)


@pytest.mark.parametrize("arm", ["thompson", "none"])
def test_a_run_killed_mid_way_resumes_from_its_checkpoint_as_if_never_stopped(tmp_path, monkeypatch, capsys, arm):
    # 40 prompts, 8 a step: 5 steps an epoch, so the kill after step 8 falls in the second epoch
    efficacy, args, setting, trial = route_trial(tmp_path)
    whole = efficacy.run_arm(arm, 0, setting, trial, args, tmp_path / "whole")
    printed = capsys.readouterr().out  # a run starting afresh says so at its step-0 scoring, then every scoring
    assert [line.split(":")[0].strip() for line in printed.splitlines() if ": held-out " in line] == [
        f"seed 0 {arm} step {step}/12" for step in (0, 4, 8, 12)
    ]
    identity = {"job": {"setting": "balanced"}, "arm": arm, "seed": 0}
    folder = tmp_path / "runs" / f"{arm}-0"

    def killed(self, args, state, control, **kwargs):
        if state.global_step == 8:  # after step 8's scoring and checkpoint, before step 9
            raise KeyboardInterrupt

    with monkeypatch.context() as patched:
        patched.setattr(efficacy.HeldOut, "on_step_begin", killed, raising=False)
        with pytest.raises(KeyboardInterrupt):
            efficacy.run_arm(arm, 0, setting, trial, args, tmp_path, efficacy_runs.RunProgress(folder, identity))
    assert [p.name for p in folder.glob("checkpoint-*")] == ["checkpoint-8"]  # the trainer keeps the last one
    assert (folder / "progress-8.json").exists()
    progress = efficacy_runs.RunProgress(folder, identity)
    assert progress.checkpoint == folder / "checkpoint-8" and [c["step"] for c in progress.curve] == [0, 4, 8]
    capsys.readouterr()
    resumed = efficacy.run_arm(arm, 0, setting, trial, args, tmp_path, progress)
    printed = capsys.readouterr().out  # a resumed run names its checkpoint and scores only the steps left
    assert f"resuming from {folder / 'checkpoint-8'} (step 8)" in printed and "step 0/12" not in printed
    measured = ("curve", "groups", "frac_reward_zero_std_per_step", "tokens_generated", "train_reward")
    for key in measured:  # the held-out scores, every group's prompt and rewards, the trainer's own log
        assert resumed[key] == whole[key], key
    # killed after its last checkpoint, before its line was written: nothing is trained again, nothing changes
    finished = efficacy.run_arm(arm, 0, setting, trial, args, tmp_path, efficacy_runs.RunProgress(folder, identity))
    assert all(finished[key] == whole[key] for key in measured)
    with pytest.raises(SystemExit, match="belongs to another run \\(differs in \\['seed'\\]\\)"):
        efficacy_runs.RunProgress(folder, {**identity, "seed": 1})
    record = json.loads((folder / "progress-12.json").read_text())
    (folder / "progress-12.json").write_text(json.dumps({**record, "curve": record["curve"][:-1]}))
    with pytest.raises(SystemExit, match="progress-12.json: expected the held-out curve through step 12"):
        efficacy_runs.RunProgress(folder, identity)
    (folder / "checkpoint-12" / "trainer_state.json").write_text('{"global_st')  # torn while saved
    (folder / "progress-12.json").unlink()  # a checkpoint without a usable state or record: cleared
    assert efficacy_runs.RunProgress(folder, identity).checkpoint is None and not folder.exists()


def efficacy_run(arm, seed, rewards, *, scoring=0, zero=(0.5, 0.5)):
    """A finished run as the runs file holds it: held-out ``rewards`` every 10 steps of 32 completions."""
    curve = [{"step": 10 * i, "reward": r, "success": r, "hard_reward": 0.0} for i, r in enumerate(rewards)]
    return {
        "arm": arm, "seed": seed, "curve": curve, "final_reward": rewards[-1], "final_hard_reward": 0.0,
        "area": sum(rewards) / len(rewards), "completions_per_step": 32, "scoring_completions": scoring,
        "zero_spread_first": zero[0], "zero_spread_second": zero[1], "all_correct_first": 0.0,
        "all_wrong_first": zero[0], "all_correct_second": 0.0, "all_wrong_second": zero[1],
        "distinct_prompts": 10, "repicked_solved_share": 0.0, "tokens_generated": 1.0, "seconds": 1.0,
    }  # fmt: skip


class TwoBaselines:
    arms = ("none", "uniform", "thompson")
    baselines = ("uniform", "none")
    metric = "accuracy"


def test_each_criterion_is_judged_against_the_baseline_better_at_it_and_completions_are_totals():
    report = pytest.importorskip("efficacy_report")
    results = [
        # uniform: the larger area, but slow to the target; none: fast to it, more zero-spread groups
        efficacy_run("uniform", 0, [0.4, 0.45, 0.48, 0.5]),  # 0.5 at step 30: 960
        efficacy_run("uniform", 1, [0.4, 0.46, 0.5, 0.55]),  # step 20: 640
        efficacy_run("none", 0, [0.3, 0.5, 0.42, 0.44], zero=(0.7, 0.7)),  # step 10: 320
        efficacy_run("none", 1, [0.3, 0.35, 0.5, 0.45], zero=(0.7, 0.7)),  # step 20: 640
        efficacy_run("thompson", 0, [0.4, 0.5, 0.6, 0.6], scoring=100, zero=(0.3, 0.3)),  # 420
        efficacy_run("thompson", 1, [0.4, 0.45, 0.45, 0.45], scoring=100, zero=(0.4, 0.4)),  # never: 960 + 100
    ]
    table, summary = report.summarise(results, TwoBaselines, 0.5)
    assert summary["references"] == {"area": "uniform", "completions": "none", "zero_spread": "uniform"}
    thompson = summary["arms"]["thompson"]
    # total over total, the never-reached run at its budget (a lower bound): (420 + 1060) / (320 + 640)
    assert thompson["completions_ratio_to_reference"]["ratio"] == pytest.approx(1480 / 960)
    assert thompson["completions_ratio_to_reference"]["bound"] == ">="
    assert thompson["completions_to_target"] == [420, None]
    assert thompson["zero_spread_cut_vs_reference"] == pytest.approx([0.2, 0.1])  # against uniform's 0.5, not 0.7
    row = next(line for line in table.splitlines() if line.startswith("| thompson |"))
    assert ">= 740 (1/2 reached)" in row and ">= 1.54" in row
    # the mean of per-seed ratios would say (420/320 + 1060/640) / 2 = 1.48: not what the goal asks
    goal = {"completions_ratio": 0.7, "zero_spread_cut": 0.10, "seeds": 2}
    verdict = report.goal_report(summary, ("thompson",), goal)
    assert "completions >=1.54x (<= 0.7x): no" in verdict and "zero-spread cut +0.15: yes" in verdict
    # the column's 2 x 100 against 0.7 x none's 960: 30% of the budget, (672 - 200) / 2 = 236 a seed, 7 steps of 32
    assert verdict.endswith(
        "Goal not met. Its column's 100 scoring completions a seed take 30% of that budget (0.7x none's 960 over "
        "2 seeds = 672), leaving 236 completions a seed, 7 steps, to reach the target. Its training alone, the column "
        "left out, took >=1.33x none's."
    )  # (1480 - 200) / 960, a lower bound as the ratio is: thompson's seed 1 never reached the target
    # a reference run that never reached the target makes its total a lower bound: the share at most, the rest at least
    censored = report.scoring_share(
        {"scoring_completions": 800, "completions_per_step": 32}, {"seeds": [0, 1], "reference_total": 4000,
        "bound": "?", "ratio": 0.9}, 0.7, "uniform",
    )  # fmt: skip
    assert (
        "take <= 57% of that budget (0.7x uniform's 4,000 over 2 seeds = 2,800), leaving >= 600 completions a "
        "seed, 19 steps" in censored
    )
    assert censored.endswith("took ?0.50x uniform's.")  # (3600 - 1600) / 4000
    spent = report.scoring_share(
        {"scoring_completions": 800, "completions_per_step": 32}, {"seeds": [0], "reference_total": 640,
        "bound": "", "ratio": 2.0}, 0.7, "uniform",
    )  # fmt: skip
    assert spent.endswith(
        "take 179% of that budget (0.7x uniform's 640 over 1 seed = 448), before its first step. Its training alone, "
        "the column left out, took 0.75x uniform's."
    )  # (1280 - 800) / 640


def test_the_pilot_sizes_the_campaign_and_fixes_the_target_every_pilot_run_reaches():
    report = pytest.importorskip("efficacy_report")
    curves = {
        "uniform": ([0.3, 0.45, 0.52], [0.35, 0.5, 0.56], [0.32, 0.55, 0.61]),
        "none": ([0.3, 0.4, 0.57], [0.35, 0.53, 0.5], [0.32, 0.44, 0.49]),  # seed 2's best: 0.49
    }
    runs = [efficacy_run(arm, seed, c) for arm, cs in curves.items() for seed, c in enumerate(cs)]
    text = report.pilot_report(runs, ("uniform", "none"), 0.05, None)  # the pilot: no target yet
    diff = [u["area"] - n["area"] for u, n in zip(runs[:3], runs[3:])]
    assert f"paired sd {statistics.stdev(diff):.4f}" in text
    assert text.endswith(
        "Every baseline run reaches 0.45, the highest multiple of 0.05 they all reach (step 0: 0.300-0.350): the "
        "campaign's --target, fixed before any other arm runs."
    )
    campaign = report.pilot_report(runs, ("uniform", "none"), 0.05, 0.5)  # a later report names its own target
    assert campaign.endswith("(step 0: 0.300-0.350); this report's --target is 0.50.")
    assert report.common_target([efficacy_run("none", 0, [0.3, 90 / 150])]) == 0.6  # 0.6 / 0.05 is 11.999... in floats
    flat = runs[:5] + [efficacy_run("none", 2, [0.32, 0.37, 0.36])]  # one run never rises a grid step past 0.35
    assert report.common_target(flat) is None
    assert "No common target: not every baseline run rose above the highest step-0 score (0.350)" in (
        report.pilot_report(flat, ("uniform", "none"), 0.05, None)
    )


def test_solved_re_picks_are_split_by_cause_by_hand():
    report = pytest.importorskip("efficacy_report")
    solved, mixed, wrong = [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]
    groups = [
        [{"row": 0, "rewards": solved}, {"row": 1, "rewards": mixed}],
        [{"row": 0, "rewards": solved}, {"row": 1, "rewards": solved}],  # row 0 again 1 step on: its group not in
        [{"row": 2, "rewards": wrong}],
        [],
        [{"row": 0, "rewards": mixed}],  # 3 steps after its last (solved) group, solved every time before
        [{"row": 1, "rewards": solved}],  # 4 steps after its last solved group, mixed at step 0
    ]
    causes = report.solved_repick_causes(groups, pending_steps=2)
    assert causes == {"pending": 1 / 7, "after_mixed": 1 / 7, "solved_only": 1 / 7, "again": 2 / 3}
    assert report.solved_repick_causes(groups, pending_steps=3)["pending"] == 1 / 7  # step 4 sees step 1's group
    assert report.solved_repick_causes(groups, pending_steps=4)["pending"] == 2 / 7  # it does not
    table = report.repick_table([{"arm": "thompson", "groups": groups, "update_delay_steps": 2}], ("thompson",))
    assert "| thompson | 1 | 0.43 | 0.14 | 0.14 | 0.14 | 0.67 |" in table


def test_a_report_without_a_finished_baseline_has_no_references_but_every_arm_s_figures():
    report = pytest.importorskip("efficacy_report")
    results = [efficacy_run("thompson", 0, [0.4, 0.5, 0.6, 0.6], scoring=100)]  # e.g. `--arms thompson` alone
    table, summary = report.summarise(results, TwoBaselines, 0.5)
    assert summary["references"] == {}
    assert summary["arms"]["thompson"]["completions_to_target"] == [420]
    assert summary["arms"]["thompson"]["completions_ratio_to_reference"] is None
    assert "| thompson | 1 (0 paired) | 0.600 (1 seed) |" in table and "420 (1/1 reached) | - |" in table
    assert "None" not in table and "area - a baseline (paired, 95% CI)" in table


def test_the_goal_is_met_only_when_every_criterion_is_over_enough_seeds():
    report = pytest.importorskip("efficacy_report")
    results = []
    for seed in range(3):
        results.append(efficacy_run("uniform", seed, [0.3, 0.4, 0.45, 0.5 + 0.01 * seed]))
        results.append(efficacy_run("none", seed, [0.3, 0.4, 0.44, 0.5], zero=(0.6, 0.6)))
        results.append(efficacy_run("thompson", seed, [0.3, 0.5 + 0.02 * seed, 0.6, 0.6], zero=(0.3, 0.3)))
    _, summary = report.summarise(results, TwoBaselines, 0.5)
    met = {"completions_ratio": 0.7, "zero_spread_cut": 0.10, "seeds": 3}
    assert report.goal_report(summary, ("thompson",), met).endswith("Goal met.")  # 320 vs 960 per seed: 0.33x
    assert "column" not in report.goal_report(summary, ("thompson",), met)  # no scoring, nothing to say of it
    assert report.goal_report(summary, ("thompson",), {**met, "seeds": 5}).endswith("Goal not met.")


def test_the_level_table_lines_curves_up_by_step():
    report = pytest.importorskip("efficacy_report")
    short = efficacy_run("uniform", 0, [0.2, 0.4])
    long = efficacy_run("uniform", 1, [0.4, 0.6, 0.8])
    for run in (short, long):
        for point in run["curve"]:
            point["level0_accuracy"] = point["reward"]
    table = report.level_table([short, long], ("uniform",))
    assert "| uniform | 10 | 0.500 | 0.500 |" in table and "| uniform | 20 | 0.800 | 0.800 |" in table


def test_the_zero_spread_relation_regresses_each_run_s_area_gain_on_its_cut_against_its_seed_s_reference():
    report = pytest.importorskip("efficacy_report")
    results = []
    for seed, ref_zero in enumerate((0.6, 0.7, 0.5)):
        results.append(efficacy_run("uniform", seed, [0.4, 0.4], zero=(ref_zero, ref_zero)))
        for arm, cut in (("thompson", 0.1), ("learnability", -0.05), ("none", 0.2)):
            # area gain 0.3 x the cut on every seed, whatever the seed's own level
            gain = 0.3 * cut
            results.append(efficacy_run(arm, seed, [0.4 + gain, 0.4 + gain], zero=(ref_zero - cut,) * 2))
    results.append(efficacy_run("gaussian", 9, [0.9, 0.9]))  # no uniform run on seed 9: left out
    unrecorded = efficacy_run("uniform", 8, [0.4, 0.4])
    del unrecorded["zero_spread_first"]  # a line from before zero-spread groups were recorded, and its seed's arm
    results += [unrecorded, efficacy_run("thompson", 8, [0.9, 0.9])]
    line = report.spread_and_area(results, "uniform")
    assert "over 9 runs on 3 seeds, each against uniform" in line
    assert "area gain = +0.300 [+0.300, +0.300] x the zero-spread cut" in line and "r = 1.00" in line
    assert "a cut of 10 points went with +0.030 area" in line
    assert report.spread_and_area([r for r in results if r["seed"] == 0], "uniform") == ""  # one seed: no interval


def test_the_draws_table_splits_each_half_s_groups_by_the_pool_s_level():
    report = pytest.importorskip("efficacy_report")
    solved, mixed, wrong = [1.0] * 4, [1.0, 0.0, 0.0, 1.0], [0.0] * 4
    levels = np.array([0, 0, 1, 2])  # rows 0 and 1 are level 0
    groups = [
        [{"row": 0, "rewards": solved}, {"row": 2, "rewards": mixed}],
        [{"row": 1, "rewards": mixed}, {"row": 2, "rewards": wrong}],
        [{"row": 3, "rewards": mixed}, {"row": 3, "rewards": solved}],  # 2nd half: level 2 only
        [{"row": 3, "rewards": wrong}, {"row": 0, "rewards": solved}],
    ]
    first, second = report.draws_by_level(groups, levels)
    assert list(first["drawn"]) == [0.5, 0.5, 0.0] and list(second["drawn"]) == [0.25, 0.0, 0.75]
    assert first["spread"] == [0.5, 0.5, None] and first["reward"] == [0.75, 0.25, None]
    assert second["spread"] == [0.0, None, 1 / 3] and second["reward"] == [1.0, None, 0.5]
    other = [[{"row": 2, "rewards": solved}]] * 4  # a second seed whose pool puts row 2 at level 0
    runs = [{"arm": "thompson", "seed": 0, "groups": groups}, {"arm": "thompson", "seed": 1, "groups": other}]
    table = report.draws_by_level_table(runs, ("thompson",), lambda seed: levels if seed == 0 else np.array([1, 1, 0]))
    # a level's spread and reward average over the seeds that drew it; level 1 in the 2nd half: neither did
    assert "| thompson | 2 | 1st | 0.75 / 0.25 / 0.00 | 0.25 / 0.50 / - | 0.88 / 0.25 / - |" in table
    assert "| thompson | 2 | 2nd | 0.62 / 0.00 / 0.38 | 0.00 / - / 0.33 | 1.00 / - / 0.50 |" in table


def test_the_sums_setting_s_splits_are_the_pools_its_committed_runs_trained_on(tmp_path, monkeypatch):
    """The report's draws-by-level table reads each seed's pool levels without a model: they must be the rows of
    the pool that seed's campaign runs trained on, which the committed column keeps (``pool.jsonl``)."""
    from factory import text_tokenizer

    from trl_curriculum import pretrained
    from trl_curriculum.offline import save_folder

    tokenizer = text_tokenizer()
    folder = save_folder(tmp_path / "tiny", tokenizer, files={"source.json": '{"source": "tiny"}'})
    monkeypatch.setattr(pretrained, "real_model_path", lambda: folder)
    args = argparse.Namespace(pool_per_level=40, held_out_per_level=30, cache=str(tmp_path), lr=None)
    setting = efficacy_settings.SETTINGS["smollm2-warm"]("smollm2-warm", args)
    committed = sorted((ROOT / "benchmarks" / "results" / "smollm2_warm_scores").glob("seed*/pool.jsonl"))
    assert committed
    for path in committed:
        rows = [json.loads(line) for line in path.read_text().splitlines()]
        seed = int(path.parent.name.removeprefix("seed"))
        assert setting.splits(seed)[0]["level"] == [row["level"] for row in rows], path


def _fake_scoring(folder: Path, difficulty: list[float], weights: str) -> None:
    """What ``trl-curriculum score`` leaves in ``folder``: the scored rows and a progress file headed by its job."""
    from datasets import Dataset

    (folder / "data").mkdir(parents=True)
    rows = {"answer": [str(i) for i in range(len(difficulty))], "difficulty": difficulty}
    Dataset.from_dict(rows).to_parquet(str(folder / "data" / "train.parquet"))
    (folder / "pass_rate_progress.jsonl").write_text(json.dumps({"job": {"model_weights": weights}}) + "\n")


def test_a_column_scored_by_other_bits_is_kept_only_if_it_scores_the_same_again(tmp_path, monkeypatch, capsys):
    sums = pytest.importorskip("sums_task")
    from datasets import Dataset

    pool = Dataset.from_dict({"prompt": ["a", "b", "c"], "answer": ["0", "1", "2"]})
    committed, recheck = tmp_path / "seed1", tmp_path / "cache" / "recheck"
    _fake_scoring(committed / "scored", [0.0, 0.5, 1.0], weights="old bits")
    rescored = {"difficulty": [0.0, 0.5, 1.0]}
    calls = []

    def score(model_path, source, out, *settings):
        calls.append(Path(out))
        if not (Path(out) / "data").exists():
            _fake_scoring(Path(out), rescored["difficulty"], weights="new bits")

    monkeypatch.setattr(sums, "_score", score)
    monkeypatch.setattr(sums, "_model_weights", lambda path: "new bits")
    column = sums.pass_rate_column("warm", pool, committed, 4, 24, recheck_dir=recheck)
    assert calls == [recheck / "scored"]  # the committed folder is not handed to the scorer, which would refuse it
    assert column["difficulty"] == [0.0, 0.5, 1.0]
    assert "every one of the 3 rows scores the same" in capsys.readouterr().out

    shutil.rmtree(recheck)
    rescored["difficulty"] = [0.0, 0.25, 1.0]
    with pytest.raises(SystemExit, match="scores 1 of 3 rows differently .*row 1: 0.5 there, 0.25 here"):
        sums.pass_rate_column("warm", pool, committed, 4, 24, recheck_dir=recheck)

    calls.clear()
    monkeypatch.setattr(sums, "_model_weights", lambda path: "old bits")  # the same bits: the scorer resumes it
    sums.pass_rate_column("warm", pool, committed, 4, 24, recheck_dir=recheck)
    assert calls == [committed / "scored"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the tie is Linux's PR_SET_PDEATHSIG")
def test_a_scorer_started_by_the_campaign_ends_when_the_campaign_is_killed(tmp_path):
    pid_file = tmp_path / "child.pid"
    parent = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; sys.path.insert(0, sys.argv[1]); from tied_process import run_tied; "
            "run_tied(['sh', '-c', 'echo $$ > ' + sys.argv[2] + '; exec sleep 120'])",
            str(ROOT / "benchmarks"),
            str(pid_file),
        ]
    )
    deadline = time.monotonic() + 120
    while not (pid_file.exists() and pid_file.read_text().strip()):
        assert parent.poll() is None and time.monotonic() < deadline, "the child never started"
        time.sleep(0.1)
    child = int(pid_file.read_text())
    os.kill(child, 0)  # alive while its parent is
    parent.kill()  # SIGKILL: the parent runs no clean-up of its own
    parent.wait()
    deadline = time.monotonic() + 30
    while _alive(child):
        assert time.monotonic() < deadline, f"the child {child} outlived its killed parent"
        time.sleep(0.1)


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a process that has not ended (a zombie, ended but not yet reaped by init, has)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_seed_resumes_only_from_a_model_that_starts_where_its_finished_runs_started():
    start = {"step": 0, "reward": 0.25, "level0_accuracy": 0.5}
    runs = [{"arm": "none", "curve": [dict(start), {"step": 10, "reward": 0.4}]}]
    efficacy_runs.check_same_start(1, dict(start), runs)
    efficacy_runs.check_same_start(1, {"step": 0, "reward": 0.9}, [])  # nothing finished: nothing to be paired with
    with pytest.raises(SystemExit, match="seed 1: the finished 'none' run .*'level0_accuracy': 0.5.*0.4"):
        efficacy_runs.check_same_start(1, {**start, "level0_accuracy": 0.4}, runs)


def test_a_real_model_bf16_job_is_refused_on_a_cpu_without_native_bfloat16(monkeypatch):
    efficacy = pytest.importorskip("curriculum_efficacy")
    monkeypatch.setattr(efficacy, "cpu_has_native_bf16", lambda: False)
    monkeypatch.setattr(sys, "argv", ["curriculum_efficacy.py", "--setting", "smollm2-warm"])
    with pytest.raises(SystemExit, match="no native bfloat16 kernels.*--no-bf16"):
        efficacy.main()  # before any model is loaded: the refusal comes first


def test_the_reasoning_gym_setting_trains_and_scores_a_level_up_run(tmp_path, monkeypatch):
    """The reasoning-gym campaign's path (issue 26) end to end on a tiny model standing in for SmolLM2: a seed's
    splits, one levelup run over chain_sum's levels, its held-out curve scored per level by the task's verifier."""
    efficacy = pytest.importorskip("curriculum_efficacy")
    pytest.importorskip("reasoning_gym")
    from factory import text_tokenizer

    from trl_curriculum import pretrained
    from trl_curriculum.offline import build_causal_lm, save_folder

    tokenizer = text_tokenizer()
    folder = save_folder(
        tmp_path / "tiny", build_causal_lm(tokenizer, seed=0), tokenizer, files={"source.json": '{"source": "tiny"}'}
    )
    monkeypatch.setattr(pretrained, "real_model_path", lambda: folder)
    args = argparse.Namespace(
        pool_per_level=2, held_out_per_level=1, lr=None, steps=2, eval_every=1, prompts_per_step=2, generations=2,
        device="cpu", bf16=False,
    )  # fmt: skip
    setting = efficacy_settings.SETTINGS["reasoning-gym"]("reasoning-gym", args)
    assert setting.job()["model"] == "tiny"
    trial = setting.prepare(0, tmp_path)
    assert len(trial["pool"]) == 8 and set(trial["pool"]["level"]) == {0, 1, 2, 3}  # 4 levels x 2 prompts
    assert setting.splits(0)[0]["level"] == trial["pool"]["level"]  # the report's draws table, without a model
    result = efficacy.run_arm("levelup", 0, setting, trial, args, tmp_path)
    assert [point["step"] for point in result["curve"]] == [0, 1, 2]
    assert all(f"level{level}_accuracy" in point for point in result["curve"] for level in range(4))
    assert result["arm_config"]["curriculum"] == "levelup" and len(result["groups"]) == 2
    # what the report assumes of the lines recorded before they held their delay (this benchmark's configuration)
    assert result["update_delay_steps"] == pytest.importorskip("efficacy_report").RECORDED_BEFORE_DELAY_STEPS
    assert all(0.0 <= point["reward"] <= 1.0 for point in result["curve"])
    assert all(point["success"] <= point["reward"] for point in result["curve"])  # exact answers within the score


@pytest.mark.parametrize("stem", ["curriculum_efficacy_smollm2_warm", "curriculum_efficacy_smollm2_warm_fp32"])
def test_the_committed_real_model_campaigns_resume_under_todays_arms(stem):
    """A changed default must not silently unpair a campaign across sessions: every finished run's recorded arm is
    the arm the setting builds today (the model-aware arms begun with per-visit decay 1 keep it)."""
    path = ROOT / "benchmarks" / "results" / f"{stem}.runs.jsonl"
    job = json.loads(path.read_text().splitlines()[0])["job"]
    setting = object.__new__(efficacy_settings.WarmSumsSetting)  # its arms need no model

    def arm_config(arm):
        return efficacy_arms.resolved_arm(setting.arm_overrides(arm))

    runs = efficacy_runs.finished_runs(path, job, arm_config, read_only=True)
    assert {"learnability", "thompson"} <= {run["arm"] for run in runs}
    assert arm_config("learnability")["curriculum_posterior_decay"] == 1.0
    assert arm_config("learnability-decay-0.5")["curriculum_posterior_decay"] == 0.5
    # a run records peer strength None, which the trainer resolves per curriculum: the committed runs ran with
    # thompson 8 and learnability 0, so a change there must pin the campaign's arms as the decay is pinned
    from trl_curriculum.config import belief_settings

    for run in runs:
        if run["arm_config"]["curriculum"] in ("learnability", "thompson"):
            fields = SimpleNamespace(**{**efficacy_arms.CURRICULUM_DEFAULTS, **arm_config(run["arm"])})
            now = belief_settings(fields, run["arm_config"]["curriculum"])
            assert now["peer_strength"] == {"thompson": 8.0, "learnability": 0.0}[run["arm_config"]["curriculum"]]


@pytest.mark.parametrize(
    ("stem", "said"),
    [
        ("curriculum_efficacy_smollm2_warm_fp32", (r"it has (\d+) of its 55 runs", r"float32 job has (\d+) of")),
        ("curriculum_efficacy_smollm2_warm", (r"decay-0.5 ones \((\d+) of its 55 runs", r"bf16 job (\d+) of 55")),
        ("curriculum_efficacy_reasoning_gym_fp32", (r"7 arms on 8 seeds; (\d+) of its 56 runs in\)",)),
    ],
)
def test_the_readme_counts_the_runs_each_campaign_has_committed(stem, said):
    """The campaigns gain runs across sessions; the README's count of them is updated by hand, so it is checked."""
    import re

    lines = (ROOT / "benchmarks" / "results" / f"{stem}.runs.jsonl").read_text().splitlines()  # a job line first
    readme = (ROOT / "README.md").read_text()
    for pattern in said:
        counts = [int(n) for n in re.findall(pattern, readme.replace("\n", " "))]
        assert counts and set(counts) == {len(lines) - 1}, (pattern, counts, len(lines) - 1)


def test_arms_named_are_trained_and_the_report_keeps_the_settings_others():
    trained, reported = efficacy_arms.chosen_arms(("none", "uniform", "thompson"), ["thompson", "levelup", "none"])
    assert trained == ("none", "thompson", "levelup")  # the setting's order, then the arms it lacks
    assert reported == ("none", "uniform", "thompson", "levelup")  # uniform's finished runs stay in the report
    assert efficacy_arms.chosen_arms(("none", "uniform"), None) == (("none", "uniform"), ("none", "uniform"))


def test_a_campaign_trains_its_deferred_arms_only_after_every_seed_of_the_others():
    order = efficacy_runs.run_order(("none", "old", "new"), ("old",), 2, {("new", 0)})
    assert order == [(0, "none"), (1, "none"), (1, "new"), (0, "old"), (1, "old")]
    assert efficacy_runs.run_order(("none", "new"), (), 2, set()) == [(0, "none"), (0, "new"), (1, "none"), (1, "new")]


def test_the_real_model_campaign_s_main_arms_are_today_s_model_aware_curricula_with_and_without_the_column():
    """What a user gets by default is what the campaign measures first: its arms not deferred run the trainer's
    defaults (the decay-1 arms it began with wait for the budget)."""
    setting = object.__new__(efficacy_settings.WarmSumsSetting)
    main_arms = [a for a in setting.model_aware_arms if a not in setting.deferred_arms]
    configs = [efficacy_arms.resolved_arm(setting.arm_overrides(a)) for a in main_arms]
    default_decay = efficacy_arms.CURRICULUM_DEFAULTS["curriculum_posterior_decay"]
    assert all(c["curriculum_posterior_decay"] == default_decay for c in configs)
    assert {(c["curriculum"], c["difficulty_column"]) for c in configs} == {
        (curriculum, column) for curriculum in ("learnability", "thompson") for column in ("difficulty", None)
    }
    assert set(setting.deferred_arms) <= set(setting.arms)


def test_a_run_s_resolved_belief_settings_are_checked_on_resume(tmp_path, monkeypatch):
    """A setting the trainer resolves per curriculum (peer strength None) is recorded as it resolved: a changed
    per-curriculum default refuses the runs file, though the arm's own settings are unchanged."""
    path, job = tmp_path / "runs.jsonl", {"setting": "smollm2-warm"}
    arms = {"thompson": {"curriculum": "thompson"}, "none": {"curriculum": "none"}}
    efficacy_runs.finished_runs(path, job, arms.get)
    with open(path, "a") as f:
        for arm in arms:
            line = {"arm": arm, "arm_config": arms[arm], "belief": efficacy_arms.resolved_belief(arms[arm]), "seed": 0}
            f.write(json.dumps(line) + "\n")
    assert efficacy_arms.resolved_belief(arms["thompson"])["peer_strength"] == 8.0
    assert efficacy_arms.resolved_belief(arms["none"]) is None
    assert len(efficacy_runs.finished_runs(path, job, arms.get)) == 2
    monkeypatch.setitem(config.PEER_STRENGTH_DEFAULTS, "thompson", 4.0)
    with pytest.raises(SystemExit, match="'thompson' \\(seed 0\\) run with belief settings \\{'peer_strength': 8.0"):
        efficacy_runs.finished_runs(path, job, arms.get)

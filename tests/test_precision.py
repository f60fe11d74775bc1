"""bf16 on a CPU without native bfloat16 kernels (TRL's default precision there) is named once, with the flag."""

import logging
from types import SimpleNamespace

import torch
from factory import grpo_trainer

from trl_curriculum import precision

CPU = torch.device("cpu")


def test_bf16_on_a_cpu_without_native_bfloat16_is_named_once(monkeypatch, caplog):
    monkeypatch.setattr(precision, "cpu_has_native_bf16", lambda: False)
    monkeypatch.setattr(precision, "_warned", False)
    args = SimpleNamespace(bf16=True, device=CPU)
    with caplog.at_level(logging.WARNING, logger="trl_curriculum.precision"):
        assert precision.warn_slow_cpu_bf16(args) and precision.warn_slow_cpu_bf16(args)
    assert sum("--bf16 false" in r.getMessage() for r in caplog.records) == 1
    assert not precision.warn_slow_cpu_bf16(SimpleNamespace(bf16=False, device=CPU))
    assert not precision.warn_slow_cpu_bf16(SimpleNamespace(bf16=True, device=torch.device("cuda")))
    monkeypatch.setattr(precision, "cpu_has_native_bf16", lambda: True)
    assert not precision.warn_slow_cpu_bf16(args)


def test_the_trainer_names_it_for_trl_defaults_on_such_a_cpu(tmp_path, monkeypatch, caplog):
    monkeypatch.setattr(precision, "cpu_has_native_bf16", lambda: False)
    monkeypatch.setattr(precision, "_warned", False)
    with caplog.at_level(logging.WARNING, logger="trl_curriculum.precision"):
        trainer = grpo_trainer(tmp_path, curriculum="uniform")  # bf16 left at TRL's default
    assert trainer.args.bf16 and "without native bfloat16" in caplog.text
    caplog.clear()
    monkeypatch.setattr(precision, "_warned", False)
    with caplog.at_level(logging.WARNING, logger="trl_curriculum.precision"):
        grpo_trainer(tmp_path, curriculum="uniform", bf16=False)
    assert "bfloat16" not in caplog.text


def test_the_probe_answers_without_raising():
    assert isinstance(precision.cpu_has_native_bf16(), bool)

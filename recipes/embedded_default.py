"""The recipes' shared rule for the embedded default: without ``--config`` and without a model, the tiny-cpu
config is read first, so ``python recipes/X.py`` runs offline and ``python recipes/X.py --max_steps 3`` runs the
same default with one change."""

from __future__ import annotations


def with_embedded_default(argv: list[str], default_config) -> list[str]:
    if "--config" in argv or any(a == "--model_name_or_path" or a.startswith("--model_name_or_path=") for a in argv):
        return argv
    return ["--config", str(default_config), *argv]

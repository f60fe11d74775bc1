import os

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def city_root(tmp_path_factory):
    """One small synthetic city for the whole session (read-only: copy it before changing files)."""
    from factory import synthetic_city

    return synthetic_city(tmp_path_factory.mktemp("city"))


@pytest.fixture(scope="session")
def vlm_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("tiny-vlm")

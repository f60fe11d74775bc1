"""The corruption matrix of the loader and the dataset build: each damage, in strict and in skip mode, gives a
named error or a skip count (episode counts adding up), never a traceback from inside ``datasets``."""

import json
import math
import shutil

import pytest

from citynav.build import build_dataset
from citynav.data import CityNav

SPLIT_FILE = "citynav/citynav_train_seen.json"


def _edit_json(root, relative, change):
    path = root / relative
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def _episode_edit(index, change):
    def edit(root):
        _edit_json(root, SPLIT_FILE, lambda records: change(records[index]))

    return edit


def _set_pose(field, value):
    def change(record):
        record["trajectory"][0][field] = value

    return change


def _map_meta(change):
    def edit(root):
        _edit_json(root, "map_meta.json", lambda meta: change(meta["maps"]["synthtown_block_0"]))

    return edit


@pytest.fixture
def city(city_root, tmp_path):
    root = tmp_path / "city"
    shutil.copytree(city_root, root)
    return root


# damage to one episode: strict names the file and the episode's index, skip mode counts it
EPISODE_DAMAGE = {
    "nan-start-x": _set_pose(0, math.nan),
    "inf-start-y": _set_pose(1, math.inf),
    "huge-start-x": _set_pose(0, 1e300),
    "off-map-start": _set_pose(1, -5000.0),
    "nan-altitude": _set_pose(2, math.nan),
    "nan-heading": _set_pose(3, math.nan),
    "null-difficulty": lambda record: record["synth_difficulty"].update(score=None),
    "text-difficulty": lambda record: record["synth_difficulty"].update(score="hard"),
    "no-trajectory": lambda record: record.update(trajectory=[]),
}


@pytest.mark.parametrize("damage", list(EPISODE_DAMAGE), ids=list(EPISODE_DAMAGE))
def test_a_damaged_episode_is_named_or_counted(city, damage):
    total = len(json.loads((city / SPLIT_FILE).read_text()))
    _episode_edit(2, EPISODE_DAMAGE[damage])(city)
    with pytest.raises(ValueError, match=r"citynav_train_seen\.json, episode 2: malformed"):
        build_dataset(CityNav(city), "train_seen", max_pixels=64 * 64)
    loaded = CityNav(city).episodes("train_seen", strict=False)
    assert [index for index, _ in loaded.skipped] == [2] and len(loaded) == total - 1
    dataset = build_dataset(CityNav(city), "train_seen", max_pixels=64 * 64, strict=False)
    assert len(dataset) == total - 1


def _truncate(relative):
    def edit(root):
        path = root / relative
        path.write_text(path.read_text()[: len(path.read_text()) // 2])

    return edit


def _processed(change):
    def edit(root):
        _edit_json(root, "cityrefer/processed_descriptions.json", change)

    return edit


# damage to a shared file: named and fatal in both modes
SHARED_DAMAGE = {
    "missing-raster": (
        lambda root: (root / "rgbd/synthtown_block_0.png").unlink(),
        FileNotFoundError,
        r"synthtown_block_0\.png not found",
    ),
    "unreadable-raster": (
        lambda root: (root / "rgbd/synthtown_block_0.png").write_bytes(b"\x89PNG\r\n\x1a\nnot a png"),
        ValueError,
        r"synthtown_block_0\.png could not be read",
    ),
    "inverted-bounds": (
        _map_meta(lambda m: m["bounds_m"].update(x_max=m["bounds_m"]["x_min"] - 10)),
        ValueError,
        r"map_meta\.json, map 'synthtown_block_0': bounds_m must have x_max > x_min",
    ),
    "nan-ground": (
        _map_meta(lambda m: m.update(ground_level_m=math.nan)),
        ValueError,
        r"map_meta\.json, map 'synthtown_block_0': bounds and ground level must be finite",
    ),
    "truncated-objects": (_truncate("cityrefer/objects.json"), ValueError, r"objects\.json is not valid JSON"),
    "null-map-descriptions": (
        _processed(lambda d: d.update(synthtown_block_0=None)),
        ValueError,
        r"processed_descriptions\.json, map 'synthtown_block_0'",
    ),
    "string-description": (
        _processed(lambda d: d["synthtown_block_0"].update({"7": ["the car"]})),
        ValueError,
        r"processed_descriptions\.json, map 'synthtown_block_0', object 7, description 0",
    ),
    "truncated-episodes": (_truncate(SPLIT_FILE), ValueError, r"citynav_train_seen\.json is not valid JSON"),
}


@pytest.mark.parametrize("damage", list(SHARED_DAMAGE), ids=list(SHARED_DAMAGE))
@pytest.mark.parametrize("strict", [True, False], ids=["strict", "skip"])
def test_damage_to_a_shared_file_names_it_and_stops_in_any_mode(city, damage, strict):
    edit, error, message = SHARED_DAMAGE[damage]
    edit(city)
    with pytest.raises(error, match=message):
        build_dataset(CityNav(city), "train_seen", max_pixels=64 * 64, strict=strict)


def test_an_unexpected_render_failure_is_named_not_a_datasets_traceback(city, monkeypatch):
    import citynav.build

    def broken(*args, **kwargs):
        raise RuntimeError("cv2 fell over")

    monkeypatch.setattr(citynav.build, "render_episode", broken)
    with pytest.raises(
        ValueError,
        match=r"split 'train_seen': episode synthtown_block_0:\d+:\d+ \(train_seen\): could "
        r"not render its map image: RuntimeError: cv2 fell over",
    ):
        build_dataset(CityNav(city), "train_seen", max_pixels=64 * 64)


@pytest.mark.parametrize("limit", [0, -2])
def test_a_negative_limit_is_refused(city_root, limit):
    with pytest.raises(ValueError, match="limit must be >= 1"):
        build_dataset(CityNav(city_root), "train_seen", limit=limit)

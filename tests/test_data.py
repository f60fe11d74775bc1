"""The loader on hand-written files in the official schema."""

import json
import math

import cv2
import numpy as np
import pytest

from citynav.data import CityNav, parse_episode_key

MAP = "testarea_block_1"


def record(obj_id=2, desc_id=0, trajectory=None, **overrides):
    base = {
        "area": "testarea",
        "block": "1",
        "object_ids": [obj_id],
        "ann_ids": [desc_id],
        "descriptions": ["the white car parked left of St Mary's church along Mill Road"],
        "trajectory": trajectory or [[5.0, 5.0, 60.0, 0.0, 0.0], [10.0, 5.0, 60.0, 0.0, 0.0]],
        "marker_positions": [[30.0, 30.0, 10.0]],
        "target_positions": [[29.0, 31.0, 10.5]],
        "total_score": 3.0,
        "dist_marker_to_target": 1.4,
        "split": "train_seen",
    }
    base.update(overrides)
    return base


def write_root(root, episodes, tiers=None, raster=True):
    (root / "citynav").mkdir(parents=True)
    (root / "cityrefer").mkdir()
    (root / "rgbd").mkdir()
    (root / "map_meta.json").write_text(
        json.dumps(
            {
                "maps": {
                    MAP: {
                        "ground_level_m": 10.0,
                        "bounds_m": {"x_min": 0.0, "y_min": 0.0, "x_max": 40.0, "y_max": 40.0},
                    }
                }
            }
        )
    )
    objects = {
        MAP: {
            "1": {
                "map_name": MAP,
                "id": 1,
                "name": "St Mary's Church",
                "object_type": "building",
                "position": [20.0, 30.0, 15.0],
                "dimension": [10.0, 6.0, 10.0],
                "descriptions": [],
                "contour": [[15, 27], [25, 27], [25, 33], [15, 33]],
            },
            "2": {
                "map_name": MAP,
                "id": 2,
                "name": "",
                "object_type": "car",
                "position": [29.0, 31.0, 10.5],
                "dimension": [2.0, 4.5, 1.5],
                "descriptions": ["the white car parked left of St Mary's church along Mill Road"],
                "contour": [],
            },
            "3": {
                "map_name": MAP,
                "id": 3,
                "name": "Mill Road",
                "object_type": "road",
                "position": [20.0, 20.0, 10.0],
                "dimension": [40.0, 8.0, 0.1],
                "descriptions": [],
                "contour": [[0, 16], [40, 16], [40, 24], [0, 24]],
            },
        }
    }
    (root / "cityrefer" / "objects.json").write_text(json.dumps(objects))
    processed = {
        MAP: {"2": [{"target": "white car", "landmarks": ["St Marys church", "Mill Road"], "surroundings": []}]}
    }
    (root / "cityrefer" / "processed_descriptions.json").write_text(json.dumps(processed))
    (root / "citynav" / "citynav_train_seen.json").write_text(json.dumps(episodes))
    for tier, records in (tiers or {}).items():
        (root / "citynav" / f"citynav_train_seen_{tier}.json").write_text(json.dumps(records))
    if raster:
        cv2.imwrite(str(root / "rgbd" / f"{MAP}.png"), np.full((400, 400, 3), 90, dtype=np.uint8))
    return root


def test_both_trajectory_encodings_and_tiers(tmp_path):
    five = record()
    six = record(desc_id=0, obj_id=2, trajectory=[[5.0, 5.0, 60.0, 0.0, 1.0, 0.0], [5.0, 10.0, 60.0, 0.0, 1.0, 0.0]])
    six["ann_ids"] = [1]
    data = CityNav(write_root(tmp_path, [five, six], tiers={"easy": [five], "hard": [six]}))
    episodes = data.episodes("train_seen")
    assert len(episodes) == 2
    first, second = episodes
    assert first.id == (MAP, 2, 0) and first.key == f"{MAP}:2:0"
    assert first.start.x_m == 5.0 and first.start.yaw_rad == 0.0 and first.start.z_m == 60.0
    assert second.start.yaw_rad == pytest.approx(math.pi / 2)  # direction (0, 1, 0): north
    assert first.target_m == (29.0, 31.0, 10.5)
    assert first.tier == "easy" and second.tier == "hard"
    assert [lm.name for lm in first.landmarks] == ["St Mary's Church", "Mill Road"]  # close spelling matched
    assert first.target_object.object_type == "car"
    assert first.processed.target == "white car"
    assert first.start_to_target_m == pytest.approx(math.hypot(24, 26))
    easy = data.episodes("train_seen", tier="easy")
    assert [e.id for e in easy] == [first.id] and easy[0].tier == "easy"
    assert data.rgb(MAP).shape == (400, 400, 3)
    assert data.frame(MAP).metres_per_pixel == pytest.approx(0.1)
    assert data.heights(MAP) is None  # the .tif is optional


def test_missing_files_name_the_path_and_what_was_expected(tmp_path):
    data = CityNav(write_root(tmp_path, [record()], raster=False))
    with pytest.raises(FileNotFoundError, match=r"rgbd/testarea_block_1.png not found: expected the RGB orthophoto"):
        data.rgb(MAP)
    with pytest.raises(FileNotFoundError, match=r"citynav_val_seen.json not found: expected the val_seen episodes"):
        data.episodes("val_seen")
    (tmp_path / "cityrefer" / "objects.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"cityrefer/objects.json not found: expected CityRefer objects"):
        CityNav(tmp_path).episodes("train_seen")


@pytest.mark.parametrize(
    "bad, reason",
    [
        (record(trajectory=[[1.0, 2.0, 3.0, 4.0]]), "must have 5"),
        ({k: v for k, v in record().items() if k != "target_positions"}, "KeyError: 'target_positions'"),
        (record(descriptions=[""]), "empty description"),
        (record(area="nowhere"), "map 'nowhere_block_1' has no metadata"),
    ],
)
def test_malformed_episode_names_file_and_index(tmp_path, bad, reason):
    write_root(tmp_path, [record(), bad])
    with pytest.raises(ValueError, match=rf"citynav_train_seen.json, episode 1: malformed .*{reason}"):
        CityNav(tmp_path).episodes("train_seen")


def test_skip_and_count_instead_of_failing(tmp_path, caplog):
    write_root(tmp_path, [record(), record(trajectory=[[1.0]]), record(), {"area": "x"}])
    loaded = CityNav(tmp_path).episodes("train_seen", strict=False)
    assert len(loaded) == 2
    assert [index for index, _ in loaded.skipped] == [1, 3]
    assert "skipped 2 malformed episode(s) of 4" in caplog.text


def test_unmatched_landmark_is_a_warning_with_the_episode_id(tmp_path):
    write_root(tmp_path, [record()])
    path = tmp_path / "cityrefer" / "processed_descriptions.json"
    path.write_text(
        json.dumps({MAP: {"2": [{"target": "white car", "landmarks": ["Atlantis Tower"], "surroundings": []}]}})
    )
    with pytest.warns(UserWarning, match=rf"Episode {MAP}:2:0: landmark 'Atlantis Tower' matches no landmark"):
        episodes = CityNav(tmp_path).episodes("train_seen")
    assert episodes[0].landmarks == ()  # kept, not dropped


def test_official_map_metadata_ships_with_the_package(tmp_path):
    data = CityNav(write_root(tmp_path, [record()]))
    assert len([m for m in data.maps if m.startswith(("birmingham", "cambridge"))]) == 40
    info = data.map_info("birmingham_block_1")
    assert (info.x_min_m, info.x_max_m) == (15.2, 400.0)


def test_episode_keys():
    assert parse_episode_key("cambridge_block_3:12:0") == ("cambridge_block_3", 12, 0)
    with pytest.raises(ValueError, match="must look like"):
        parse_episode_key("cambridge_block_3")

"""The CityNav domain model (typed maps, objects, episodes) and the loader of the official on-disk layout.

Layout under a data root (the official release, or what ``citynav synth`` writes)::

    citynav/citynav_{split}[_{easy|medium|hard}].json   episodes (no suffix: all tiers)
    cityrefer/objects.json                              {map: {object_id: object}}
    cityrefer/processed_descriptions.json               {map: {object_id: [{target, landmarks, surroundings}]}}
    rgbd/<map>.png                                      RGB orthophoto (10 px/m officially)
    rgbd/<map>.tif                                      max-height raster (optional)
    map_meta.json                                       optional: bounds / ground level of maps not shipped

Bounds and ground levels of the 40 official blocks ship with this package (``citynav/map_meta.json``,
figures from the benchmark's code); a root's own ``map_meta.json`` adds or overrides maps. Everything here
is in metres; pixels are ``geometry.MapFrame``'s business.
"""

from __future__ import annotations

import difflib
import json
import logging
import math
import re
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from .geometry import MapFrame, Pose, box_from_centre

logger = logging.getLogger(__name__)

SPLITS = ("train_seen", "val_seen", "val_unseen", "test_unseen")
TIERS = ("easy", "medium", "hard")
PACKAGED_MAP_META = Path(__file__).with_name("map_meta.json")


@dataclass(frozen=True)
class MapInfo:
    """One city block: its extent in metres and its ground level."""

    name: str
    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float
    ground_level_m: float

    def frame(self, metres_per_pixel: float = 0.1) -> MapFrame:
        return MapFrame.from_bounds(self.x_min_m, self.y_min_m, self.x_max_m, self.y_max_m, metres_per_pixel)


@dataclass(frozen=True)
class CityObject:
    """A CityRefer object; a *landmark* when it has a name. Positions, dimensions and contours in metres."""

    map_name: str
    id: int
    name: str
    object_type: str
    position_m: tuple[float, float, float]
    dimension_m: tuple[float, float, float]
    descriptions: tuple[str, ...] = ()
    contour_m: tuple[tuple[float, float], ...] = ()

    @property
    def is_landmark(self) -> bool:
        return bool(self.name)

    @property
    def box_m(self) -> list[float]:
        """``[x1, y1, x2, y2]``: position +- dimension / 2 (CityRefer's box)."""
        x, y, _ = self.position_m
        dx, dy, _ = self.dimension_m
        return box_from_centre(x, y, dx, dy)

    @property
    def polygon_m(self) -> list[tuple[float, float]]:
        """The OSM-like contour when there is one, else the box's corners."""
        if len(self.contour_m) >= 3:
            return list(self.contour_m)
        x1, y1, x2, y2 = self.box_m
        return [(x1, y1), (x2, y1), (x2, y2), (x1, y2)]


@dataclass(frozen=True)
class ProcessedDescription:
    """CityNav's parse of a description: the target phrase, landmark names and surrounding phrases."""

    target: str
    landmarks: tuple[str, ...] = ()
    surroundings: tuple[str, ...] = ()


@dataclass(frozen=True)
class Episode:
    """One navigation episode: start pose, target, the human description and what it refers to."""

    map_name: str
    object_id: int
    desc_id: int
    start: Pose
    target_m: tuple[float, float, float]
    description: str
    split: str
    trajectory: tuple[Pose, ...]
    marker_m: tuple[float, float, float] | None = None  # where the annotator's last marker was
    processed: ProcessedDescription | None = None
    target_object: CityObject | None = None
    landmarks: tuple[CityObject, ...] = ()
    tier: str | None = None
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def id(self) -> tuple[str, int, int]:
        """CityNav's episode identity: ``(map_name, object_id, desc_id)``."""
        return (self.map_name, self.object_id, self.desc_id)

    @property
    def key(self) -> str:
        """The id as one string, ``"map:object:desc"`` (what datasets and CLIs use)."""
        return f"{self.map_name}:{self.object_id}:{self.desc_id}"

    @property
    def start_to_target_m(self) -> float:
        return self.start.distance_2d_m(self.target_m[0], self.target_m[1])

    @property
    def target_phrase(self) -> str:
        return self.processed.target if self.processed and self.processed.target else self.description


@dataclass
class EpisodeSet:
    """Episodes of one split (and tier), with what was skipped and why (``strict=False`` only)."""

    episodes: list[Episode]
    path: Path
    skipped: list[tuple[int, str]] = field(default_factory=list)

    def __len__(self):
        return len(self.episodes)

    def __iter__(self):
        return iter(self.episodes)

    def __getitem__(self, index):
        return self.episodes[index]


def parse_episode_key(key: str) -> tuple[str, int, int]:
    """``"map:object:desc"`` -> ``(map_name, object_id, desc_id)``, or a ``ValueError`` saying what is expected."""
    parts = key.rsplit(":", 2)
    if len(parts) != 3 or not parts[1].lstrip("-").isdigit() or not parts[2].lstrip("-").isdigit():
        raise ValueError(
            f"Episode id {key!r} must look like 'map_name:object_id:desc_id', e.g. 'birmingham_block_1:12:0'."
        )
    return parts[0], int(parts[1]), int(parts[2])


def pose_from_record(values) -> Pose:
    """A trajectory entry: ``(x, y, z, yaw, pitch)`` or ``(x, y, z, dx, dy, dz)`` (yaw = atan2(dy, dx))."""
    values = [float(v) for v in values]
    if len(values) == 5:
        x, y, z, yaw, _pitch = values
        return Pose(x, y, z, yaw)
    if len(values) == 6:
        x, y, z, dx, dy, _dz = values
        return Pose(x, y, z, math.atan2(dy, dx))
    raise ValueError(
        f"a trajectory pose must have 5 (x,y,z,yaw,pitch) or 6 (x,y,z,dx,dy,dz) numbers, got {len(values)}"
    )


def _checked_processed(raw, path: Path, shape: str) -> dict:
    """``processed_descriptions.json`` as loaded, after checking every level of its shape (a shared file: an
    error names it and stops, whatever the mode)."""
    if not isinstance(raw, dict):
        raise ValueError(f"{path} must hold {shape}, got {type(raw).__name__}.")
    for map_name, objects in raw.items():
        if not isinstance(objects, dict):
            raise ValueError(f"{path}, map {map_name!r}: expected {{object_id: [descriptions]}}, got {objects!r:.60}.")
        for object_id, entries in objects.items():
            if not isinstance(entries, list):
                raise ValueError(
                    f"{path}, map {map_name!r}, object {object_id}: expected a list, got {entries!r:.60}."
                )
            for index, entry in enumerate(entries):
                ok = (
                    isinstance(entry, dict)
                    and all(isinstance(entry.get(key) or [], list) for key in ("landmarks", "surroundings"))
                    and isinstance(entry.get("target") or "", str)
                )
                if not ok:
                    raise ValueError(
                        f"{path}, map {map_name!r}, object {object_id}, description {index}: expected "
                        f"{{target: str, landmarks: [str], surroundings: [str]}}, got {entry!r:.60}."
                    )
    return raw


def _normalise_name(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def read_json(path: Path, what: str):
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: expected {what}.")
    with open(path, encoding="utf-8") as f:
        try:
            return json.load(f)
        except json.JSONDecodeError as error:
            raise ValueError(f"{path} is not valid JSON ({what}): {error}") from None


def load_map_meta(root: Path | None = None) -> dict[str, MapInfo]:
    """Packaged official map metadata, extended or overridden by ``root/map_meta.json`` when present."""
    sources = [PACKAGED_MAP_META] + (
        [root / "map_meta.json"] if root is not None and (root / "map_meta.json").exists() else []
    )
    maps: dict[str, MapInfo] = {}
    for path in sources:
        data = read_json(
            path, "map metadata {'maps': {name: {ground_level_m, bounds_m: {x_min, y_min, x_max, y_max}}}}"
        )
        for name, meta in data.get("maps", {}).items():
            try:
                b = meta["bounds_m"]
                info = MapInfo(
                    name,
                    float(b["x_min"]),
                    float(b["y_min"]),
                    float(b["x_max"]),
                    float(b["y_max"]),
                    float(meta["ground_level_m"]),
                )
            except (KeyError, TypeError, ValueError) as error:
                raise ValueError(
                    f"{path}, map {name!r}: bad metadata ({error!r}); expected ground_level_m and bounds_m."
                ) from None
            values = (info.x_min_m, info.y_min_m, info.x_max_m, info.y_max_m, info.ground_level_m)
            if not all(math.isfinite(v) for v in values):
                raise ValueError(
                    f"{path}, map {name!r}: bounds and ground level must be finite numbers, got {values}."
                )
            if not (info.x_max_m > info.x_min_m and info.y_max_m > info.y_min_m):
                raise ValueError(f"{path}, map {name!r}: bounds_m must have x_max > x_min and y_max > y_min, got {b}.")
            maps[name] = info
    return maps


class CityNav:
    """A CityNav data root: maps, objects, processed descriptions, episodes and rasters (cached).

    Args:
        root (`str` or `Path`): The data root (see the module docstring for its layout).
        raster_cache_bytes (`int`, defaults to 1 GiB): Budget of the in-memory raster cache (least recently
            used rasters are dropped first). A full official block is ~3848 x 4000 x 3 bytes = 46 MB.
    """

    def __init__(self, root, raster_cache_bytes: int = 1 << 30):
        self.root = Path(root)
        if not self.root.is_dir():
            raise FileNotFoundError(
                f"{self.root} is not a directory: expected a CityNav data root (citynav/, cityrefer/, rgbd/)."
            )
        self.maps = load_map_meta(self.root)
        self.raster_cache_bytes = raster_cache_bytes
        self._rasters: OrderedDict[tuple[str, str], np.ndarray | None] = OrderedDict()
        self._objects: dict[str, dict[int, CityObject]] | None = None
        self._processed: dict | None = None

    # -- objects -----------------------------------------------------------------------------------------------
    @property
    def objects(self) -> dict[str, dict[int, CityObject]]:
        if self._objects is None:
            path = self.root / "cityrefer" / "objects.json"
            raw = read_json(
                path, "CityRefer objects {map: {object_id: {name, object_type, position, dimension, contour, ...}}}"
            )
            objects: dict[str, dict[int, CityObject]] = {}
            if not isinstance(raw, dict):
                raise ValueError(
                    f"{path} must hold an object {{map: {{object_id: object}}}}, got {type(raw).__name__}."
                )
            for map_name, entries in raw.items():
                if not isinstance(entries, dict):
                    raise ValueError(
                        f"{path}, map {map_name!r}: expected {{object_id: object}}, got {type(entries).__name__}."
                    )
                objects[map_name] = {}
                for object_id, obj in entries.items():
                    try:
                        objects[map_name][int(object_id)] = CityObject(
                            map_name=map_name,
                            id=int(object_id),
                            name=str(obj.get("name") or ""),
                            object_type=str(obj.get("object_type") or ""),
                            position_m=tuple(float(v) for v in obj["position"]),
                            dimension_m=tuple(float(v) for v in obj["dimension"]),
                            descriptions=tuple(obj.get("descriptions") or ()),
                            contour_m=tuple((float(p[0]), float(p[1])) for p in (obj.get("contour") or ())),
                        )
                    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as error:
                        raise ValueError(
                            f"{path}, map {map_name!r}, object {object_id}: malformed ({error!r})."
                        ) from None
            self._objects = objects
        return self._objects

    @property
    def processed_descriptions(self) -> dict:
        if self._processed is None:
            path = self.root / "cityrefer" / "processed_descriptions.json"
            shape = "processed descriptions {map: {object_id: [{target, landmarks, surroundings}]}}"
            raw = read_json(path, shape)
            self._processed = _checked_processed(raw, path, shape)
        return self._processed

    def check_shared_files(self) -> None:
        """Load and check ``objects.json`` and ``processed_descriptions.json`` (both cached). Called before the
        first episode is read, so damage to a shared file names that file and stops, in any mode, instead of
        being blamed on (and skipped with) every episode."""
        objects, processed = self.objects, self.processed_descriptions
        if not objects and not processed:
            logger.warning("%s: objects.json and processed_descriptions.json are both empty", self.root / "cityrefer")

    def landmarks(self, map_name: str) -> list[CityObject]:
        return [obj for obj in self.objects.get(map_name, {}).values() if obj.is_landmark]

    def match_landmark(self, map_name: str, name: str) -> CityObject | None:
        """The map's landmark of that name (normalised; a close spelling counts, as CityNav's parser matched)."""
        candidates = {}
        for landmark in self.landmarks(map_name):
            candidates.setdefault(_normalise_name(landmark.name), landmark)
        key = _normalise_name(name)
        if key in candidates:
            return candidates[key]
        close = difflib.get_close_matches(key, list(candidates), n=1, cutoff=0.85)
        return candidates[close[0]] if close else None

    # -- episodes ----------------------------------------------------------------------------------------------
    def episode_path(self, split: str, tier: str | None = None) -> Path:
        if tier is not None and tier not in TIERS:
            raise ValueError(f"Unknown difficulty tier {tier!r}; expected one of {TIERS} or None (all).")
        suffix = "" if tier is None else f"_{tier}"
        return self.root / "citynav" / f"citynav_{split}{suffix}.json"

    def episodes(self, split: str, tier: str | None = None, strict: bool = True) -> EpisodeSet:
        """Episodes of ``split`` (one tier, or all). Strict by default: a malformed episode raises, naming its
        file and index; with ``strict=False`` it is skipped, counted and reported at the end (never silently)."""
        path = self.episode_path(split, tier)
        records = read_json(path, f"the {split} episodes (a JSON list of CityNav trajectory records)")
        if not isinstance(records, list):
            raise ValueError(f"{path} must hold a JSON list of episodes, got {type(records).__name__}.")
        tier_of = self._tier_index(split) if tier is None else None
        self.check_shared_files()
        episodes, skipped = [], []
        for index, record in enumerate(records):
            try:
                episode = self._episode(record, split, tier)
                if tier_of is not None and episode.id in tier_of:
                    episode = replace(episode, tier=tier_of[episode.id])
            except (KeyError, TypeError, ValueError, IndexError) as error:
                reason = f"{type(error).__name__}: {error}"
                if strict:
                    raise ValueError(
                        f"{path}, episode {index}: malformed ({reason}). Fix it, or load with strict=False to skip "
                        "and count such episodes."
                    ) from None
                skipped.append((index, reason))
                continue
            episodes.append(episode)
        if skipped:
            logger.warning(
                "%s: skipped %d malformed episode(s) of %d; first: episode %d (%s)",
                path,
                len(skipped),
                len(records),
                *skipped[0],
            )
        return EpisodeSet(episodes, path, skipped)

    def _tier_index(self, split: str) -> dict[tuple, str]:
        index = {}
        for tier in TIERS:
            path = self.episode_path(split, tier)
            if path.is_file():
                for record in read_json(path, f"the {split} {tier} episodes"):
                    try:
                        index[
                            (
                                f"{record['area']}_block_{record['block']}",
                                int(record["object_ids"][0]),
                                int(record["ann_ids"][0]),
                            )
                        ] = tier
                    except (KeyError, TypeError, ValueError, IndexError):
                        continue  # malformed there too: reported when that file itself is loaded
        return index

    def _episode(self, record: dict, split: str, tier: str | None) -> Episode:
        map_name = f"{record['area']}_block_{record['block']}"
        if map_name not in self.maps:
            raise ValueError(
                f"map {map_name!r} has no metadata (bounds, ground level) in {PACKAGED_MAP_META} or "
                f"{self.root / 'map_meta.json'}"
            )
        object_id, desc_id = int(record["object_ids"][0]), int(record["ann_ids"][0])
        trajectory = tuple(pose_from_record(p) for p in record["trajectory"])
        if not trajectory:
            raise ValueError("empty trajectory")
        for index, pose in enumerate(trajectory):
            if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.z_m, pose.yaw_rad)):
                raise ValueError(f"trajectory pose {index} {pose} is not finite")
        info, start = self.maps[map_name], trajectory[0]
        if not (info.x_min_m <= start.x_m <= info.x_max_m and info.y_min_m <= start.y_m <= info.y_max_m):
            raise ValueError(
                f"start ({start.x_m}, {start.y_m}) lies outside map {map_name}'s bounds "
                f"x [{info.x_min_m}, {info.x_max_m}], y [{info.y_min_m}, {info.y_max_m}]"
            )
        target = tuple(float(v) for v in record["target_positions"][-1])
        if len(target) != 3 or not all(math.isfinite(v) for v in target):
            raise ValueError(f"target position {target} is not a finite (x, y, z)")
        markers = record.get("marker_positions") or []
        marker = tuple(float(v) for v in markers[-1]) if markers else None
        if marker is not None and (len(marker) != 3 or not all(math.isfinite(v) for v in marker)):
            raise ValueError(f"marker position {marker} is not a finite (x, y, z)")
        description = record["descriptions"][0]
        if not isinstance(description, str) or not description.strip():
            raise ValueError("empty description")
        if "synth_difficulty" in record:
            score = record["synth_difficulty"].get("score") if isinstance(record["synth_difficulty"], dict) else None
            if isinstance(score, bool) or not isinstance(score, (int, float)) or not math.isfinite(score):
                raise ValueError(f"synth_difficulty.score {score!r} is not a finite number")
        processed = self._processed_description(map_name, object_id, desc_id)
        landmarks = []
        for name in processed.landmarks if processed else ():
            landmark = self.match_landmark(map_name, name)
            if landmark is None:
                warnings.warn(
                    f"Episode {map_name}:{object_id}:{desc_id}: landmark {name!r} matches no landmark of {map_name}.",
                    stacklevel=3,
                )
            elif landmark not in landmarks:
                landmarks.append(landmark)
        known = {
            "area",
            "block",
            "object_ids",
            "ann_ids",
            "descriptions",
            "trajectory",
            "marker_positions",
            "target_positions",
            "total_score",
            "dist_marker_to_target",
            "split",
            "dist_start_to_target",
        }
        return Episode(
            map_name=map_name,
            object_id=object_id,
            desc_id=desc_id,
            start=trajectory[0],
            target_m=target,
            description=description.strip(),
            split=str(record.get("split") or split),
            trajectory=trajectory,
            marker_m=marker,
            processed=processed,
            target_object=self.objects.get(map_name, {}).get(object_id),
            landmarks=tuple(landmarks),
            tier=tier,
            extra={k: v for k, v in record.items() if k not in known},
        )

    def _processed_description(self, map_name: str, object_id: int, desc_id: int) -> ProcessedDescription | None:
        entries = self.processed_descriptions.get(map_name, {}).get(str(object_id))
        if not entries or not 0 <= desc_id < len(entries):
            return None
        entry = entries[desc_id]
        return ProcessedDescription(
            str(entry.get("target") or ""), tuple(entry.get("landmarks") or ()), tuple(entry.get("surroundings") or ())
        )

    def episode(self, key: str, split: str | None = None) -> Episode:
        """Find an episode by ``"map:object:desc"`` in one split, or in every split present."""
        wanted = parse_episode_key(key)
        for name in [split] if split else SPLITS:
            if self.episode_path(name).is_file():
                for episode in self.episodes(name):
                    if episode.id == wanted:
                        return episode
        raise KeyError(
            f"No episode {key!r} in {'split ' + split if split else 'any split'} under {self.root / 'citynav'}."
        )

    # -- rasters -----------------------------------------------------------------------------------------------
    def rgb(self, map_name: str) -> np.ndarray:
        """The map's RGB orthophoto, ``(height, width, 3)`` uint8, north up."""
        image = self._raster(map_name, "png")
        if image is None:
            raise FileNotFoundError(
                f"{self.root / 'rgbd' / (map_name + '.png')} not found: expected the RGB orthophoto of map {map_name}."
            )
        return image

    def scaled_rgb(self, map_name: str, frame: MapFrame) -> np.ndarray:
        """The orthophoto resampled to ``frame`` (area interpolation), cached like the rasters: renders at the
        same scale (every query of an evaluation) then skip the resize, the costliest step of a render."""
        full = self.rgb(map_name)
        size = frame.size_px
        if size == (full.shape[1], full.shape[0]):
            return full
        key = (map_name, f"rgb@{size[0]}x{size[1]}")
        if key not in self._rasters:
            self._store(key, cv2.resize(full, size, interpolation=cv2.INTER_AREA))
        self._rasters.move_to_end(key)
        return self._rasters[key]

    def check_raster(self, map_name: str) -> None:
        """Check, without decoding it, that the map's orthophoto is there and a readable image (PNG chunks and
        checksums): a build checks every map it needs before its first row, not an hour into it."""
        from PIL import Image, UnidentifiedImageError

        path = self.root / "rgbd" / f"{map_name}.png"
        if not path.is_file():
            raise FileNotFoundError(f"{path} not found: expected the RGB orthophoto of map {map_name}.")
        try:
            with Image.open(path) as image:
                image.verify()
        except (OSError, SyntaxError, UnidentifiedImageError, ValueError) as error:
            raise ValueError(f"{path} could not be read as an image (expected an RGB PNG): {error}") from None

    def heights(self, map_name: str) -> np.ndarray | None:
        """The map's max-height raster in metres (``rgbd/<map>.tif``), or None when it is not there."""
        return self._raster(map_name, "tif")

    def frame(self, map_name: str) -> MapFrame:
        """The frame of the map's raster: its bounds at the raster's own metres per pixel."""
        info = self.map_info(map_name)
        height, width = self.rgb(map_name).shape[:2]
        return info.frame((info.x_max_m - info.x_min_m) / width)

    def map_info(self, map_name: str) -> MapInfo:
        if map_name not in self.maps:
            raise KeyError(f"Map {map_name!r} has no metadata; known maps: {sorted(self.maps)[:8]}...")
        return self.maps[map_name]

    @property
    def cached_raster_bytes(self) -> int:
        return sum(a.nbytes for a in self._rasters.values() if a is not None)

    def _raster(self, map_name: str, kind: str) -> np.ndarray | None:
        key = (map_name, kind)
        if key in self._rasters:
            self._rasters.move_to_end(key)
            return self._rasters[key]
        path = self.root / "rgbd" / f"{map_name}.{kind}"
        if not path.is_file():
            array = None
        elif kind == "png":
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is None:
                raise ValueError(f"{path} could not be read as an image (expected an RGB PNG).")
            array = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        else:
            array = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if array is None:
                raise ValueError(f"{path} could not be read as a height raster (expected a float TIFF).")
            array = array.astype(np.float32)
        self._store(key, array)
        return array

    def _store(self, key, array: np.ndarray | None) -> None:
        self._rasters[key] = array
        while self.cached_raster_bytes > self.raster_cache_bytes and len(self._rasters) > 1:
            self._rasters.popitem(last=False)

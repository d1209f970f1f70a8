"""Table D: association, running estimates, duplicates, negative evidence, files, telemetry."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mapping.semantic import TOPIC, MapObservation, SemanticMap, SemanticMapParams
from robot.interface import CameraIntrinsics
from semnav.errors import ConfigError, InputError
from semnav.telemetry import MemoryTelemetry

K = CameraIntrinsics(640, 480, 615.0, 615.0, 320.0, 240.0)


def obs(label: str, x: float, y: float, conf: float = 0.8, z: float = 0.5) -> MapObservation:
    return MapObservation(label, conf, np.array([x, y, z]))


def test_noisy_views_of_two_objects_give_two_entries_near_the_truth() -> None:
    rng = np.random.default_rng(1)
    truth = {"chair": (1.0, 2.0), "refrigerator": (4.0, -1.0)}
    d = SemanticMap()
    for k in range(30):
        frame = [
            obs(lab, x + rng.normal(0, 0.08), y + rng.normal(0, 0.08), 0.6 + 0.3 * rng.random())
            for lab, (x, y) in truth.items()
        ]
        d.update(frame, stamp_ns=k * 100)
    ents = d.entries()
    assert sorted(e.label for e in ents) == ["chair", "refrigerator"]
    for e in ents:
        assert np.hypot(e.xy[0] - truth[e.label][0], e.xy[1] - truth[e.label][1]) < 0.05
        assert e.n_observations == 30 and e.last_seen_ns == 2900 and e.first_seen_ns == 0
        assert 0.6 < e.confidence <= 0.9


def test_two_same_label_objects_in_one_frame_stay_apart() -> None:
    d = SemanticMap(SemanticMapParams(min_observations=2))
    for k in range(3):
        d.update([obs("chair", 0.0, 0.0), obs("chair", 0.5, 0.0)], k)
    assert len(d.entries("chair")) == 2
    # a different label at the same place is a different entry
    d.update([obs("couch", 0.0, 0.0)], 4)
    assert len(d.entries("couch", include_tentative=True)) == 1


def test_drifting_duplicates_are_merged() -> None:
    d = SemanticMap(SemanticMapParams(associate_radius_m=0.3, merge_radius_m=0.35))
    # two views far apart (0.5 m) give two entries; later views fall between them and pull them together
    d.update([obs("tv", 0.0, 0.0)], 0)
    d.update([obs("tv", 0.5, 0.0)], 1)
    assert len(d.entries("tv", include_tentative=True)) == 2
    for k in range(6):
        d.update([obs("tv", 0.25, 0.0, 0.9)], 2 + k)
    ents = d.entries("tv", include_tentative=True)
    assert len(ents) == 1 and ents[0].n_observations == 8
    assert ents[0].xy[0] == pytest.approx(0.25, abs=0.06)


def test_tentative_entries_are_not_reported_and_low_confidence_is_ignored() -> None:
    d = SemanticMap()
    k = d.params.min_observations
    assert k > 1
    for t in range(k - 1):
        d.update([obs("cup", 1, 1)], t)
    assert d.query("cup") is None and len(d.entries(include_tentative=True)) == 1
    d.update([obs("cup", 1, 1)], k)
    assert d.query("cup") is not None
    d.update([obs("bed", 3, 3, conf=0.1)] * 3, 2)
    assert d.entries("bed", include_tentative=True) == []


def test_query_best_confidence_or_nearest_reachable() -> None:
    d = SemanticMap()
    for k in range(4):
        d.update([obs("chair", 0, 0, 0.95), obs("chair", 5, 0, 0.5)], k)
    assert d.query("chair").xy == pytest.approx((0, 0), abs=1e-9)
    robot = np.array([6.0, 0.0])
    # entry at the origin is behind a wall (unreachable): the far one is chosen
    reach = lambda xy: None if xy[0] < 1 else float(np.hypot(*(np.array(xy) - robot)))  # noqa: E731
    assert d.query("chair", path_length_m=reach).xy[0] == pytest.approx(5.0)
    assert d.query("chair", path_length_m=lambda xy: None) is None
    assert d.query("toilet") is None


def test_nearest_query_with_a_lower_bound_plans_fewer_paths_for_the_same_answer() -> None:
    d = SemanticMap()
    xs = [1.0, 3.0, 6.0, 9.0, 12.0]
    for k in range(4):
        d.update([obs("chair", x, 0.0) for x in xs], k)
    robot = np.array([0.0, 0.0])
    detour = {3.0: 2.0}  # the entry at x = 1 lies behind a wall: its path is 2 m longer than it looks

    def path(xy: tuple[float, float]) -> float:
        calls.append(xy[0])
        return float(np.hypot(*(np.array(xy) - robot))) + (8.0 if abs(xy[0] - 1.0) < 0.1 else 0.0) \
            + detour.get(round(xy[0]), 0.0)

    def straight(xy: tuple[float, float]) -> float:
        return float(np.hypot(*(np.array(xy) - robot)))

    calls: list[float] = []
    exhaustive = d.query("chair", path_length_m=path)
    assert len(calls) == len(xs)
    calls = []
    pruned = d.query("chair", path_length_m=path, lower_bound_m=straight)
    assert pruned.id == exhaustive.id and pruned.xy[0] == pytest.approx(3.0, abs=0.1)
    # x = 1 (9 m, behind the wall) and x = 3 (5 m) are planned; 6, 9 and 12 are at least 6 m away
    assert sorted(round(c) for c in calls) == [1, 3]


def _camera_looking_along_x() -> np.ndarray:
    # camera at (0, 0, 0.5) in map looking along +x: optical z -> map x, x -> -y, y -> -z
    T = np.eye(4)
    T[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
    T[:3, 3] = (0, 0, 0.5)
    return T


def test_an_object_in_view_but_not_detected_is_forgotten() -> None:
    d = SemanticMap(SemanticMapParams(forget_after_misses=3))
    for k in range(5):
        d.update([obs("vase", 2.0, 0.0, z=0.5)], k)
    T = _camera_looking_along_x()
    wall = np.full((480, 640), 3.5, np.float32)  # the vase is gone: the wall behind it shows
    d.update([], 10, T, wall, K)
    d.update([], 11, T, wall, K)
    assert d.entries("vase")[0].misses == 2
    d.update([], 12, T, wall, K)
    assert d.entries("vase", include_tentative=True) == []


def test_occluded_or_out_of_view_objects_are_kept() -> None:
    d = SemanticMap(SemanticMapParams(forget_after_misses=2, min_observations=2))
    for k in range(3):
        d.update([obs("vase", 2.0, 0.0, z=0.5), obs("clock", -2.0, 0.0, z=0.5)], k)
    T = _camera_looking_along_x()
    box_in_front = np.full((480, 640), 1.0, np.float32)  # something at 1 m hides the vase at 2 m
    for k in range(5):
        d.update([], 10 + k, T, box_in_front, K)
    assert sorted(e.label for e in d.entries()) == ["clock", "vase"]  # clock is behind the camera
    assert all(e.misses == 0 for e in d.entries())


def test_save_load_round_trip_and_bad_files(tmp_path: Path) -> None:
    d = SemanticMap()
    for k in range(3):
        d.update([obs("book", 1.0, 2.0), obs("sink", -1.0, 0.5, 0.7)], 100 + k)
    path = tmp_path / "d.json"
    d.save(path)
    d2 = SemanticMap.load(path)
    assert d2.entries() == d.entries()
    d2.update([obs("book", 1.1, 2.0)], 200)  # ids continue after a load
    assert d2.query("book").n_observations == 4
    doc = json.loads(path.read_text())
    doc["entries"][0]["label"] = "spaceship"
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="spaceship"):
        SemanticMap.load(path)
    path.write_text('{"format": "semnav-semantic-map", "version": 1, "next_id": 0, "entries": [{"id": 0}]}')
    with pytest.raises(ConfigError, match=r"d\.json: key 'entries\.0\.label'"):
        SemanticMap.load(path)
    path.write_text("{not json")
    with pytest.raises(ConfigError, match=r"d\.json:1:2: not valid JSON"):
        SemanticMap.load(path)


def test_bad_observations_raise_before_anything_changes() -> None:
    d = SemanticMap()
    with pytest.raises(InputError, match="'unicorn' is not one of the 80 COCO"):
        d.update([obs("chair", 0, 0), obs("unicorn", 0, 0)], 0)
    assert len(d) == 0
    with pytest.raises(InputError, match="invalid map position"):
        d.update([MapObservation("chair", 0.9, np.array([np.nan, 0, 0]))], 0)
    with pytest.raises(InputError, match="together"):
        d.update([], 0, T_map_camera=np.eye(4))


def test_each_change_is_published_as_a_scene_update() -> None:
    tel = MemoryTelemetry()
    d = SemanticMap(SemanticMapParams(forget_after_misses=1, min_observations=1), tel)
    d.update([obs("chair", 2.0, 0.0)], 5)
    d.update([], 6)  # no change, nothing published
    msgs = tel.on(TOPIC)
    assert len(msgs) == 1
    ent = msgs[0].entities[0]
    assert ent.frame_id == "map" and ent.id == "object-0" and "chair" in ent.texts[0].text
    assert ent.cubes[0].pose.position.x == pytest.approx(2.0)
    d.update([], 7, _camera_looking_along_x(), np.full((480, 640), 3.5, np.float32), K)
    last = tel.on(TOPIC)[-1]
    assert [x.id for x in last.deletions] == ["object-0"] and len(last.entities) == 0


def test_an_often_seen_entry_needs_more_contradicting_views() -> None:
    d = SemanticMap(SemanticMapParams(forget_after_misses=3))
    for k in range(10):
        d.update([obs("vase", 2.0, 0.0, z=0.5)], k)
    T = _camera_looking_along_x()
    wall = np.full((480, 640), 3.5, np.float32)
    for k in range(4):
        d.update([], 20 + k, T, wall, K)
    assert d.entries("vase")[0].misses == 4  # 10 observations: kept until 5 misses
    d.update([], 30, T, wall, K)
    assert d.entries("vase", include_tentative=True) == []


def _sized(label: str, x: float, y: float, extent_m: float, z: float = 0.5) -> MapObservation:
    return MapObservation(label, 0.8, np.array([x, y, z]), extent_m)


def test_a_large_object_whose_centroid_moves_with_the_view_stays_one_entry() -> None:
    # a 2 m bed: the centroid of its visible part moves by up to ~0.8 m between views
    d = SemanticMap(SemanticMapParams(min_observations=1))
    for k, (x, y) in enumerate([(3.0, 0.0), (3.7, 0.3), (2.5, -0.3), (3.3, 0.6), (2.7, 0.4)]):
        d.update([_sized("bed", x, y, 2.0)], k)
    assert len(d.entries("bed")) == 1 and d.entries("bed")[0].n_observations == 5
    assert d.association_radius_m(2.0) == pytest.approx(1.0)
    assert d.association_radius_m(10.0) == pytest.approx(1.5)  # capped
    # small objects keep the plain radius: two cups 0.7 m apart stay two entries
    for k in range(3):
        d.update([_sized("cup", 1.0, 0.0, 0.1), _sized("cup", 1.0, 0.7, 0.1)], 10 + k)
    assert len(d.entries("cup")) == 2
    # without extent scaling the bed falls apart into several entries
    plain = SemanticMap(SemanticMapParams(min_observations=1, associate_extent_frac=0.0))
    for k, (x, y) in enumerate([(3.0, 0.0), (3.7, 0.3), (2.5, -0.3), (3.3, 0.6), (2.7, 0.4)]):
        plain.update([_sized("bed", x, y, 2.0)], k)
    assert len(plain.entries("bed")) > 1


def test_misses_count_only_where_the_entry_should_be_clearly_visible() -> None:
    T = _camera_looking_along_x()
    wall = np.full((480, 640), 3.9, np.float32)  # nothing in front of the wall: the entries are not there
    d = SemanticMap(SemanticMapParams(forget_after_misses=2, min_observations=1))
    for k in range(3):
        d.update([_sized("sports ball", 3.5, 0.0, 0.2),    # 0.2 m at 3.5 m: ~35 px, too small to be found
                  _sized("couch", 2.0, 0.0, 2.5),          # 2.5 m wide at 2 m: wider than the image
                  _sized("vase", 2.0, 0.0, 0.3)], k)       # 0.3 m at 2 m: ~90 px, clearly visible
    for k in range(3):
        d.update([], 10 + k, T, wall, K)
    assert sorted(e.label for e in d.entries()) == ["couch", "sports ball"]
    assert all(e.misses == 0 for e in d.entries())
    # the same small ball nearer (1.5 m: ~80 px) is contradicted and forgotten
    near = SemanticMap(SemanticMapParams(forget_after_misses=2, min_observations=1))
    for k in range(3):
        near.update([_sized("sports ball", 1.5, 0.0, 0.2)], k)
    for k in range(2):
        near.update([], 10 + k, T, wall, K)
    assert near.entries(include_tentative=True) == []


def test_duplicates_of_a_large_object_merge_within_a_grown_radius() -> None:
    d = SemanticMap(SemanticMapParams(min_observations=1))
    assert d.merge_radius_m(0.2) == pytest.approx(0.35) and d.merge_radius_m(2.0) == pytest.approx(0.35 / 0.6)
    # one observation per entry per frame: two views of a 2 m table in one frame start two entries
    d.update([_sized("dining table", 1.0, 0.0, 2.0), _sized("dining table", 1.5, 0.0, 2.0)], 0)
    assert len(d.entries("dining table")) == 1  # 0.5 m apart: merged (the plain 0.35 m would keep two)
    small = SemanticMap(SemanticMapParams(min_observations=1))
    small.update([_sized("cup", 1.0, 0.0, 0.1), _sized("cup", 1.5, 0.0, 0.1)], 0)
    assert len(small.entries("cup")) == 2


def test_one_wide_view_does_not_make_an_entry_large() -> None:
    d = SemanticMap(SemanticMapParams(min_observations=1))
    for k in range(4):
        d.update([_sized("tv", 2.0, 0.0, 0.8)], k)
    d.update([_sized("tv", 2.0, 0.0, 3.8)], 5)  # the mask bled over a bookshelf once
    (e,) = d.entries("tv")
    assert e.extent_m == pytest.approx((4 * 0.8 + 3.8) / 5)
    assert d.association_radius_m(e.extent_m) < 1.0
    d.update([_sized("tv", 3.2, 0.0, 0.8)], 6)  # a second tv 1.2 m away stays its own entry
    assert len(d.entries("tv")) == 2


def test_an_entry_a_close_look_contradicts_is_removed_and_the_deletion_published() -> None:
    tel = MemoryTelemetry()
    d = SemanticMap(SemanticMapParams(min_observations=1), tel)
    d.update([obs("tv", 1.0, 0.0), obs("tv", 4.0, 0.0)], 5)
    first = min(d.entries("tv"), key=lambda e: e.xy[0])
    gone = d.remove(first.id, 9, reason="not seen from the goal")
    assert gone.id == first.id and gone.xy == first.xy
    assert [e.xy[0] for e in d.entries("tv")] == [pytest.approx(4.0)]
    last = tel.on(TOPIC)[-1]
    assert [x.id for x in last.deletions] == [f"object-{first.id}"] and len(last.entities) == 1
    with pytest.raises(InputError, match=f"no entry #{first.id}"):
        d.remove(first.id, 10)


def test_view_says_whether_an_entry_is_clearly_in_view_partly_hidden_or_out() -> None:
    d = SemanticMap(SemanticMapParams(min_observations=1))
    d.update([obs("vase", 2.0, 0.0, z=0.5), obs("clock", -2.0, 0.0, z=0.5), obs("couch", 1.0, 0.0, z=0.5)], 1)
    d.update([MapObservation("couch", 0.8, np.array([1.0, 0.0, 0.5]), extent_m=2.0)], 2)
    ids = {e.label: e.id for e in d.entries()}
    T, wall = _camera_looking_along_x(), np.full((480, 640), 3.5, np.float32)
    assert d.view(ids["vase"], T, wall, K) == "clear"
    assert d.view(ids["clock"], T, wall, K) == "out"  # behind the camera
    assert d.view(ids["couch"], T, wall, K) == "centre"  # wider than the image at 1 m
    assert d.view(ids["vase"], T, np.full((480, 640), 1.5, np.float32), K) == "hidden"
    with pytest.raises(InputError, match="no entry #99"):
        d.view(99, T, wall, K)

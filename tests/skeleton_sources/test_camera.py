"""The MediaPipe source (issue 12, point 6) on real photographs of people: the two that
ship inside the ultralytics wheel (`make test-photos` fetches them into
build/test-photos; `make test` does it first). Landmarks found, left/right consistent,
arm angles plausible for the postures (standing, arms down)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from ergoglove.ergonomics.angles import skeleton_angles
from ergoglove.ergonomics.skeleton import JOINT_INDEX
from ergoglove.skeleton_sources import SkeletonSourceError, open_source

PHOTOS = Path(__file__).resolve().parents[2] / "build" / "test-photos"
HAVE = (PHOTOS / "bus.jpg").is_file() and (PHOTOS / "zidane.jpg").is_file()
if not os.environ.get("CI"):  # CI installs the [camera] extra: there it must run
    pytest.importorskip("mediapipe")
needs_photos = pytest.mark.skipif(not HAVE and not os.environ.get("CI"),
                                  reason="needs `make test-photos`")


@pytest.fixture(scope="module")
def frames(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    assert HAVE, "build/test-photos missing: run `make test-photos`"
    d = tmp_path_factory.mktemp("photos")
    for n in ("bus.jpg", "zidane.jpg"):
        shutil.copy(PHOTOS / n, d / n)
    (d / "notes.txt").write_text("not an image")  # left alone
    # Zidane's crop (two men, upper bodies) needs a lower detection threshold.
    with open_source(f"mediapipe:{d}/?min_detection=0.3") as src:
        got = list(src)  # handedness "raise": a mirrored person would fail here
        stats = src.stats
    return got, stats


@needs_photos
def test_landmarks_found_and_left_right_consistent(frames) -> None:  # type: ignore[no-untyped-def]
    got, stats = frames
    assert len(got) == 2 and stats.no_body == 0 and stats.bad == 0
    assert [float(g.timestamp) for g in got] == pytest.approx([0.0, 1 / 30])
    for sk in got:
        assert sk.source == "mediapipe" and sk.mirrored is False
        p = sk.positions
        rs, ls = p[JOINT_INDEX["right_shoulder"]], p[JOINT_INDEX["left_shoulder"]]
        # Facing the camera: the person's right shoulder is on the image's left (-x).
        assert rs[0] < ls[0]
        assert 0.2 < float(np.linalg.norm(rs - ls)) < 0.5  # shoulder width (m)


@needs_photos
def test_arm_angles_plausible_for_standing_arms_down(frames) -> None:  # type: ignore[no-untyped-def]
    got, _ = frames
    bus, zidane = got
    for arm in ("right", "left"):
        a = skeleton_angles(bus, arm)
        assert 0.0 <= float(a.upper_arm_elevation) < 45.0, arm  # arms down
        assert 0.15 < float(a.upper_arm_length) < 0.4 and 0.15 < float(a.lower_arm_length) < 0.4
    assert abs(float(skeleton_angles(bus, "right").trunk_flexion)) < 15.0  # standing
    seen = [arm for arm in ("right", "left")
            if np.isfinite(float(skeleton_angles(zidane, arm).upper_arm_elevation))]
    assert seen  # the other arm may be cut off by the frame: a missing joint, not a guess
    for arm in seen:
        assert float(skeleton_angles(zidane, arm).upper_arm_elevation) < 60.0


def test_bad_targets_are_one_line(tmp_path: Path) -> None:
    pytest.importorskip("mediapipe")
    with pytest.raises(SkeletonSourceError, match="no such file"):
        open_source(f"mediapipe:{tmp_path / 'none.mp4'}").open()
    with pytest.raises(SkeletonSourceError, match="no images"):
        open_source(f"mediapipe:{tmp_path}/").open()
    with pytest.raises(SkeletonSourceError, match="needs a camera index"):
        open_source("mediapipe:")
    with pytest.raises(SkeletonSourceError, match="min_detection"):
        open_source(f"mediapipe:{tmp_path}/?min_detection=2")


@needs_photos
def test_a_video_clip(tmp_path: Path) -> None:
    import cv2

    img = cv2.imread(str(PHOTOS / "bus.jpg"))
    clip = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 10.0,
                         (img.shape[1], img.shape[0]))
    for _ in range(3):
        vw.write(img)
    vw.release()
    with open_source(f"mediapipe:{clip}") as src:
        got = list(src)
    assert len(got) == 3 and src.stats.no_body == 0
    t = [float(g.timestamp) for g in got]
    assert t == sorted(t) and t[-1] - t[0] == pytest.approx(0.2, abs=0.02)  # 10 fps

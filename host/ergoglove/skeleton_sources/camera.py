"""Skeletons from a webcam, a video file or a folder of images, with MediaPipe Pose
(``pip install 'ergoglove[camera]'``: mediapipe 0.10.14, whose pose models ship inside
its wheel, ``mp.solutions.pose``; nothing is downloaded at run time).

``mediapipe:0`` (camera index), ``mediapipe:clip.mp4`` (a video), ``mediapipe:folder/``
(images, in name order; still images are run with ``static_image_mode``). Options:
``min_detection=0.5`` (MediaPipe's min_detection_confidence), ``min_visibility=0.5``,
``fps=30`` (the timestamps of a folder). The model is the "full" one (complexity 1),
the one inside the wheel: "lite" and "heavy" are downloaded at run time by mediapipe.
MediaPipe's *world* landmarks are used (metres, origin at the
hips, x to the image's right, y down, z away from the camera); a landmark below
``min_visibility`` is a missing joint (``from_mediapipe_world``). A frame with nobody
found is counted (``stats.no_body``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ..ergonomics.skeleton import Skeleton
from ..ergonomics.sources import from_mediapipe_world
from .base import HandednessPolicy, SkeletonSource
from .errors import SkeletonSourceError

__all__ = ["IMAGE_SUFFIXES", "MediapipeSource"]

IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp"})


class MediapipeSource(SkeletonSource):
    """``mediapipe:0|clip.mp4|folder/[?min_detection=0.5&min_visibility=0.5&fps=30]``."""

    def __init__(self, target: str, *, min_detection: float = 0.5,
                 min_visibility: float = 0.5, fps: float = 30.0,
                 handedness: HandednessPolicy = "raise", spec: str | None = None) -> None:
        super().__init__(spec or f"mediapipe:{target}", handedness=handedness)
        if not (0.0 <= min_visibility <= 1.0 and 0.0 <= min_detection <= 1.0 and fps > 0):
            raise SkeletonSourceError(
                f"{self.spec}: min_detection and min_visibility in 0..1, fps > 0")
        self.target, self.min_detection = target, float(min_detection)
        self.min_visibility, self.fps = float(min_visibility), float(fps)
        self.live = target.isdigit()
        self._images: list[Path] = []
        self._cap: Any = None
        self._pose: Any = None
        self._n = 0
        self._t0 = 0.0

    def _open(self) -> None:
        try:
            import cv2
            import mediapipe as mp
        except ImportError as e:
            raise SkeletonSourceError(
                f"{self.spec}: needs MediaPipe: pip install 'ergoglove[camera]' ({e})") from None
        self._cv2 = cv2
        path = Path(self.target)
        static = False
        if self.target.isdigit():
            self._cap = cv2.VideoCapture(int(self.target))
        elif path.is_dir():
            self._images = sorted(p for p in path.iterdir()
                                  if p.suffix.lower() in IMAGE_SUFFIXES)
            if not self._images:
                raise SkeletonSourceError(f"{self.spec}: no images in {path}")
            static = True
        elif path.is_file():
            self._cap = cv2.VideoCapture(str(path))
        else:
            raise SkeletonSourceError(f"cannot read {path}: no such file or directory")
        if self._cap is not None and not self._cap.isOpened():
            self._cap.release()
            self._cap = None
            raise SkeletonSourceError(f"{self.spec}: cannot open the camera or video")
        self._pose = mp.solutions.pose.Pose(static_image_mode=static, model_complexity=1,
                                            min_detection_confidence=self.min_detection)
        self._t0 = time.monotonic()

    def _close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
        if self._pose is not None:
            self._pose.close()
            self._pose = None

    def _next_image(self) -> tuple[np.ndarray | None, float, str]:
        cv2 = self._cv2
        if self._images:
            if self._n >= len(self._images):
                return None, 0.0, ""
            p = self._images[self._n]
            img = cv2.imread(str(p))
            t = self._n / self.fps
            self._n += 1
            if img is None:
                self._count("bad", f"{p}: not a readable image")
                return np.zeros(0), t, str(p)
            return img, t, str(p)
        ok, img = self._cap.read()
        if not ok:
            return None, 0.0, ""
        self._n += 1
        if self.live:
            t = time.monotonic() - self._t0
        else:
            ms = float(self._cap.get(cv2.CAP_PROP_POS_MSEC))
            t = ms / 1000.0 if ms > 0 else (self._n - 1) / self.fps
        return img, t, f"{self.target} frame {self._n}"

    def _recv(self, timeout: float | None) -> tuple[Skeleton, str] | None:
        while True:
            img, t, where = self._next_image()
            if img is None:
                self._end()
                return None
            if img.size == 0:
                continue
            res = self._pose.process(self._cv2.cvtColor(img, self._cv2.COLOR_BGR2RGB))
            lm = res.pose_world_landmarks
            if lm is None:
                self._count("no_body")
                continue
            a = np.array([(p.x, p.y, p.z, p.visibility) for p in lm.landmark],
                         dtype=np.float64)
            sk = from_mediapipe_world(a, timestamp=t, min_visibility=self.min_visibility,
                                      handedness="off")
            return sk, where

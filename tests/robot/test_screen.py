"""The head-screen card: 1024x600, colour by RULA action level."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from ergoglove.robot import action_level_for_score, render_score_card, write_score_card_png
from ergoglove.robot.screen import colour_rgb


def test_png_is_1024_by_600(tmp_path: Path) -> None:
    path = tmp_path / "card.png"
    write_score_card_png(path, 3)
    img = imread(path)
    assert img.shape[:2] == (600, 1024)


@pytest.mark.parametrize(("score", "level"), [(1, 1), (2, 1), (3, 2), (4, 2), (5, 3), (6, 3),
                                              (7, 4), (9, 4)])
def test_score_bands(score: int, level: int) -> None:
    assert action_level_for_score(score) == level


def test_colour_differs_by_action_level() -> None:
    corners = {}
    for level, score in ((1, 1), (2, 3), (3, 5), (4, 7)):
        img = render_score_card(score)
        assert img.shape == (600, 1024, 3) and img.dtype == np.uint8
        corners[level] = tuple(int(c) for c in img[10, 10])
        assert corners[level] == colour_rgb(level)
    assert len(set(corners.values())) == 4
    # the big number is drawn: the card is not a flat colour
    assert len(np.unique(render_score_card(2).reshape(-1, 3), axis=0)) > 2


def test_explicit_level_and_no_data() -> None:
    assert tuple(render_score_card(2, action_level=4)[10, 10]) == colour_rgb(4)
    grey = tuple(int(c) for c in render_score_card(None)[10, 10])
    assert grey not in {colour_rgb(k) for k in range(1, 5)}
    with pytest.raises(ValueError):
        render_score_card(0)

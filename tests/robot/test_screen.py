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


@pytest.mark.parametrize(("score", "level"), [(1, 1), (2, 2), (3, 2), (4, 2), (5, 3), (6, 3),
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


def test_card_agrees_with_the_assistants_threshold() -> None:
    # The assistant acts at its threshold (default 2): the card must not say green there.
    at = render_score_card(2)
    assert tuple(int(c) for c in at[10, 10]) != colour_rgb(1)
    assert tuple(int(c) for c in render_score_card(1)[10, 10]) == colour_rgb(1)
    # a higher trigger: below it green, at it not green
    assert action_level_for_score(3, threshold=4) == 1
    assert action_level_for_score(4, threshold=4) == 2
    assert tuple(int(c) for c in render_score_card(3, threshold=4)[10, 10]) == colour_rgb(1)


@pytest.mark.parametrize("bad", [0, 10, 13, -1])
def test_out_of_range_scores_are_refused(bad: int) -> None:
    with pytest.raises(ValueError):
        render_score_card(bad)
    with pytest.raises(ValueError):
        action_level_for_score(bad)


@pytest.mark.parametrize("bad", [True, 2.0, "3", None])
def test_non_int_scores_are_refused(bad: object) -> None:
    with pytest.raises(TypeError):
        action_level_for_score(bad)  # type: ignore[arg-type]


def test_robot_refuses_impossible_scores_before_showing_them() -> None:
    from ergoglove.robot import BaxterRobot

    robot = BaxterRobot()
    robot.display_score(3)
    shown = robot.screen_image()
    for bad in (10, 0, True, "5"):
        with pytest.raises((TypeError, ValueError)):
            robot.display_score(bad)  # type: ignore[arg-type]
    assert robot.screen_image() is shown  # the refused score changed nothing
    robot.display_score(np.int64(2), threshold=3)
    assert tuple(int(c) for c in robot.screen_image()[10, 10]) == colour_rgb(1)

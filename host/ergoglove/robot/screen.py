"""Baxter's head screen (1024x600): the RULA arm/wrist score as a colour-coded card.

The paper shows "the RULA arm score in real-time, with colour coded title cards" on
Baxter's screen without saying which colour means what; we colour by RULA action level
(McAtamney & Corlett 1993): 1 green, 2 yellow, 3 orange, 4 red. The arm/wrist score is
put in action-level bands the way the grand score is (1-2, 3-4, 5-6, 7+) unless the
caller passes the level; that banding is ours (RULA defines action levels on the grand
score only). The card also agrees with the assistant: a score at or above its trigger
``threshold`` (default 2, the assistant's default) is never green "acceptable" (at least
level 2), and a score below it is green. The arm/wrist (table A) score is 1..9; anything
else is refused. It is repeated here rather than imported so that the robot layer stays at
the bottom of the stack.

Rendering uses matplotlib's Agg canvas directly (no pyplot, no global state), so it is
safe in a headless process and from any thread that owns its figure.
"""

from __future__ import annotations

import os

import numpy as np
import numpy.typing as npt

# matplotlib is imported where a card is drawn: importing it costs more than a second,
# and every simulated robot imports this module while a study or a test may never
# render a card.

__all__ = [
    "ACTION_LEVEL_COLOURS",
    "DEFAULT_TRIGGER_SCORE",
    "MAX_ARM_SCORE",
    "NO_DATA_COLOUR",
    "SCREEN_HEIGHT",
    "SCREEN_WIDTH",
    "action_level_for_score",
    "colour_rgb",
    "render_score_card",
    "write_score_card_png",
]

SCREEN_WIDTH, SCREEN_HEIGHT = 1024, 600  # Baxter's head display, pixels

ACTION_LEVEL_COLOURS: dict[int, str] = {
    1: "#2e9e44",  # acceptable
    2: "#f2d21b",  # investigate further
    3: "#f28c1b",  # investigate and change soon
    4: "#d62b2b",  # investigate and change immediately
}
NO_DATA_COLOUR = "#6b6b6b"
_TEXT_ON = {1: "white", 2: "black", 3: "black", 4: "white"}
_LEVEL_TEXT = {
    1: "acceptable",
    2: "investigate further",
    3: "investigate, change soon",
    4: "change immediately",
}


MAX_ARM_SCORE = 9  # RULA table A (upper arm x lower arm x wrist x wrist twist) tops at 9
DEFAULT_TRIGGER_SCORE = 2  # the assistant's default threshold (AssistantConfig.threshold)


def check_score(score: object, name: str = "score") -> int:
    """A RULA arm/wrist score: an int 1..9 (numpy ints accepted, bools refused)."""
    if isinstance(score, bool | np.bool_) or not isinstance(score, int | np.integer):
        raise TypeError(f"{name} must be an int, got {score!r}")
    if not 1 <= int(score) <= MAX_ARM_SCORE:
        raise ValueError(f"{name} must be 1..{MAX_ARM_SCORE} (RULA table A), got {score}")
    return int(score)


def action_level_for_score(score: int, threshold: int = DEFAULT_TRIGGER_SCORE) -> int:
    """Action-level band of a score: 1-2 -> 1, 3-4 -> 2, 5-6 -> 3, 7+ -> 4, except that a
    score at or above the assistant's ``threshold`` is at least level 2 and one below it
    is level 1 (the card must not say "acceptable" while the robot is acting)."""
    score = check_score(score)
    threshold = check_score(threshold, "threshold")
    if score < threshold:
        return 1
    band = 1 if score <= 2 else 2 if score <= 4 else 3 if score <= 6 else 4
    return max(2, band)


def render_score_card(
    score: int | None,
    *,
    action_level: int | None = None,
    label: str = "RULA arm/wrist score",
    detail: str | None = None,
    threshold: int = DEFAULT_TRIGGER_SCORE,
) -> npt.NDArray[np.uint8]:
    """The card as an RGB image, shape (600, 1024, 3), uint8. ``score=None`` draws a grey
    "no data" card (the score must never be shown from missing data)."""
    threshold = check_score(threshold, "threshold")
    if score is None:
        colour, fg, big, level_text = NO_DATA_COLOUR, "white", "\u2013", "no data"
    else:
        score = check_score(score)
        level = (action_level_for_score(score, threshold) if action_level is None
                 else int(action_level))
        if level not in ACTION_LEVEL_COLOURS:
            raise ValueError(f"action level must be 1..4, got {action_level}")
        colour, fg = ACTION_LEVEL_COLOURS[level], _TEXT_ON[level]
        big, level_text = str(int(score)), f"action level {level}: {_LEVEL_TEXT[level]}"
    dpi = 100
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(SCREEN_WIDTH / dpi, SCREEN_HEIGHT / dpi), dpi=dpi, facecolor=colour)
    canvas = FigureCanvasAgg(fig)
    fig.text(0.5, 0.86, label, ha="center", va="center", fontsize=40, color=fg,
             fontweight="bold")
    fig.text(0.5, 0.47, big, ha="center", va="center", fontsize=190, color=fg,
             fontweight="bold")
    fig.text(0.5, 0.12, detail if detail is not None else level_text, ha="center",
             va="center", fontsize=30, color=fg)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    if rgba.shape[:2] != (SCREEN_HEIGHT, SCREEN_WIDTH):  # would be a matplotlib dpi quirk
        raise RuntimeError(f"rendered {rgba.shape[1]}x{rgba.shape[0]}, not 1024x600")
    return np.ascontiguousarray(rgba[:, :, :3]).copy()


def write_score_card_png(
    path: str | os.PathLike[str],
    score: int | None,
    *,
    action_level: int | None = None,
    label: str = "RULA arm/wrist score",
    detail: str | None = None,
    threshold: int = DEFAULT_TRIGGER_SCORE,
) -> None:
    """Render the card (as ``render_score_card``) and write it as a 1024x600 PNG."""
    img = render_score_card(score, action_level=action_level, label=label, detail=detail,
                            threshold=threshold)
    from matplotlib.image import imsave

    imsave(os.fspath(path), img, format="png")


def colour_rgb(level: int) -> tuple[int, int, int]:
    """The card colour of an action level as 0-255 RGB (for tests and other displays)."""
    h = ACTION_LEVEL_COLOURS[level].lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


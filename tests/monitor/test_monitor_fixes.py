"""The monitor's screen as an operator reads it: the digits drawn right, labels over
their columns, a sensor's state and rate reflecting a fault or a link drop within a
second, the card's words agreeing with the assistant's threshold, 80x24 holding it all
with the key hints."""

from __future__ import annotations

import re

from rich.console import Console
from test_monitor import frame, state

from ergoglove.monitor.live import Keys
from ergoglove.monitor.state import SensorView
from ergoglove.monitor.view import big, render


def _text(s, width: int, height: int | None = None) -> str:  # type: ignore[no-untyped-def]
    c = Console(record=True, width=width, height=height, color_system=None)
    c.print(render(s, width, height))
    return c.export_text()


def test_the_big_two_has_its_lower_stroke_on_the_left() -> None:
    rows = big("2")
    assert rows == ["███", "  █", "███", "█  ", "███"]
    text = _text(state(frame=frame(2)), 120)
    card = [ln.split("┃")[1] for ln in text.splitlines() if ln.count("┃") == 2]
    card_rows = [ln for ln in card if "█" in ln]
    assert len(card_rows) == 5, text
    starts = [ln.index("█") for ln in card_rows]
    # centred as one block: the top, middle, lower-left and bottom strokes start together
    assert starts[0] == starts[2] == starts[3] == starts[4] == starts[1] - 2


def test_quaternion_labels_sit_over_their_values() -> None:
    lines = _text(state(), 120).splitlines()
    head = next(ln for ln in lines if "sensor" in ln and "mag" in ln)
    hand = next(ln for ln in lines if "hand" in ln and "Hz" in ln)
    values = [m.span() for m in re.finditer(r"[+-]\d\.\d{3}", hand)]
    letters = [m.start() for m in re.finditer(r"(?<= )[wxyz](?= |$)", head)]
    assert len(values) == 4 and len(letters) == 4, (head, hand)
    for (start, end), col in zip(values, letters, strict=True):
        assert start <= col < end, (head, hand)


def test_a_sensor_that_stops_being_valid_falls_to_0_hz_within_a_second() -> None:
    v = SensorView()
    v.times.extend(i * 0.01 for i in range(200))  # 100 Hz for 2 s, then a fault
    assert 95 <= v.rate(now=1.99, since=0.0) <= 105
    assert v.rate(now=2.5, since=0.0) < 55
    assert v.rate(now=3.0, since=0.0) == 0.0  # the other sensor's samples go on
    # samples read in a burst: 100 in 10 ms do not make 10 kHz
    b = SensorView()
    b.times.extend(5.0 + i * 0.0001 for i in range(100))
    assert b.rate(now=5.01, since=0.0) <= 100


def test_a_link_drop_shows_no_sensor_ok() -> None:
    s = state()
    s.last_sample_wall = 98.0  # 2 s ago on the state's clock: the link is down
    text = _text(s, 120)
    sensor_lines = [ln for ln in text.splitlines() if " Hz " in ln]
    assert len(sensor_lines) == 2
    assert all(" ok " not in ln and "no link" in ln for ln in sensor_lines)
    assert "NO DATA" in text


def test_the_card_agrees_with_the_assistant_threshold() -> None:
    at = _text(state(frame=frame(2), threshold=2), 120)
    assert "acceptable" not in at
    assert "at/above threshold 2" in at and "the assistant acts" in at
    below = _text(state(frame=frame(2), threshold=3), 120)
    assert "below threshold 3" in below


def test_80x24_holds_glove_score_rula_assistant_and_key_hints() -> None:
    text = _text(state(frame=frame(5), threshold=2,
                       settings="threshold 2, hysteresis 3 deg, arm right"), 80, 24)
    lines = text.rstrip("\n").splitlines()
    assert len(lines) <= 24
    assert all(len(ln) <= 80 for ln in lines)
    for needed in ("hand", "forearm", "RULA", "A: upper 3", "assistant", "threshold 2",
                   "q quit", "p pause", "r reset counters", "m mark"):
        assert needed in text, needed


def test_keys_pause_reset_and_mark() -> None:
    s = state()

    class Display:
        paused = False

        def toggle_pause(self) -> None:
            self.paused = not self.paused

    d = Display()
    k = Keys(s, d)  # type: ignore[arg-type]
    k.handle("p")
    assert d.paused
    k.handle("r")
    assert s.samples == 0 and s.gaps == 0
    k.handle("m")
    assert s.events[-1].startswith("mark 1 at")
    k.handle("q")
    assert k.quit.is_set()

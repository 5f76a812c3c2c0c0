"""``ergoglove monitor``: the live terminal view (rich).

``state.MonitorState`` is the model (a session sink, updated at the data's rate),
``view.render(state, width)`` draws it (pure: a state in, a rich renderable out), and
``live.run_live`` refreshes it at ~10 Hz from its own thread.
"""

from .state import MonitorState, SensorView

__all__ = ["MonitorState", "SensorView"]

"""The robot assistant: the paper's six causes, their responses, and the decision logic.

Uses ``ergoglove.ergonomics`` and ``ergoglove.rula`` only; the robot layer turns a
:class:`Decision` (body frame) into robot motion and calls ``Assistant.done``.
"""

from .assistant import Assistant, AssistantConfig, Decision, Why, decide_recording
from .causes import PRIORITY, Cause, CauseAngles, CauseThresholds, Response, response

__all__ = [
    "PRIORITY",
    "Assistant",
    "AssistantConfig",
    "Cause",
    "CauseAngles",
    "CauseThresholds",
    "Decision",
    "Response",
    "Why",
    "decide_recording",
    "response",
]

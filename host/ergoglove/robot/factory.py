"""``make_robot(spec)``: the robot a session drives, from ``--robot baxter-sim`` or
``--robot rosbridge://HOST:9090``. Everything above gets a ``RobotInterface``."""

from __future__ import annotations

from .baxter_robot import BaxterConfig, BaxterRobot
from .interface import RobotInterface

__all__ = ["ROBOT_CHOICES", "make_robot"]

ROBOT_CHOICES = "baxter-sim | rosbridge://HOST:9090"


def make_robot(spec: str, config: BaxterConfig | None = None) -> RobotInterface:
    """The simulated Baxter (``baxter-sim``) or a real one over rosbridge. A bad spec is a
    ValueError with one line saying what is accepted."""
    if not isinstance(spec, str):
        raise ValueError(f"--robot must be {ROBOT_CHOICES}, got {spec!r}")
    if spec == "baxter-sim":
        return BaxterRobot(config)
    if spec.startswith(("rosbridge://", "ws://")):
        from .rosbridge import RosbridgeBaxter, parse_rosbridge_url

        parse_rosbridge_url(spec)  # the URL's own error first, before connecting
        return RosbridgeBaxter(spec, config)
    raise ValueError(f"--robot must be {ROBOT_CHOICES}, got {spec!r}")

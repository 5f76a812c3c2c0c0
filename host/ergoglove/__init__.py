"""ergoglove: host library for the ergoglove IMU glove.

Layers call only downwards:
transport -> protocol -> stream (glove) -> ergonomics -> assistant -> robot.
"""

__version__ = "0.1.0"

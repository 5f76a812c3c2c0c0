"""The study's glove goes through the bytes: SAMPLE frames -> Session (Receiver,
SampleTracker) -> Pipeline, with the glove's own drifting clock at an unknown offset."""

from __future__ import annotations

import numpy as np

from ergoglove.experiment import SessionSpec, StudyConfig, build_session
from ergoglove.pipeline import Pipeline

CFG = StudyConfig(participants=1, trials=1, hold_s=2.0, seed=5)


def _loop(mode: str = "robot_assisted"):  # noqa: ANN202
    return build_session(SessionSpec(0, 0, mode, 0, 1.79, "female"), CFG)  # type: ignore[arg-type]


def test_a_corrupted_byte_is_counted_by_the_decoder_and_scoring_goes_on() -> None:
    loop = _loop()
    loop.sensors.glove.corrupt_every = 25
    loop.calibrate()
    loop.set_target("1")
    loop.advance(loop.t + 4.0)
    c = loop.decoder_counters
    made = loop.sensors.glove.samples_made
    assert c["crc_errors"] >= made // 25 - 2  # every flipped frame caught, none passed
    assert c["frames"] <= made - c["crc_errors"] + 2
    assert isinstance(loop.pipeline, Pipeline)  # the one pipeline of live/demo/replay
    t, s, v = loop.frame_arrays()
    assert v[t > loop.t - 2].mean() > 0.9  # the others still scored
    # Latency at the robot: first motion is when a joint of the holding arm moved, after
    # a control step that follows the command - never the command's own instant.
    moved = [r for r in loop.responses if r.accepted and r.t_first_motion is not None]
    assert moved, "target 1 provokes a response within 4 s"
    for r in moved:
        assert r.t_decision + 1e-4 < r.t_first_motion < r.t_decision + 0.2
        assert r.latency_s == r.t_first_motion - r.onset_t - r.transient_s


def test_clean_stream_no_errors_and_the_clock_is_fitted() -> None:
    loop = _loop()
    glove = loop.sensors.glove
    assert glove.drift != 0.0 and glove.boot_offset_s > 1.0  # nothing known to the host
    loop.calibrate()
    steps: list = []
    loop.on_step = steps.append
    loop.set_target("2")
    loop.advance(loop.t + 3.0)
    assert loop.decoder_counters["crc_errors"] == 0
    gt = np.array([st.t for st in steps if st.kind == "glove"])
    assert gt.size > 250
    # The mapped sample times land on the glove's 100 Hz grid of the loop clock within the
    # link's delay (1..4 ms), although the device clock is offset by seconds and drifts.
    err = gt - np.round(gt * 100.0) / 100.0
    assert np.all(err > -0.001) and np.all(err < 0.006), (err.min(), err.max())


def test_the_camera_goes_through_a_live_skeleton_source() -> None:
    """The simulated tracker's frames reach the loop as a live camera's do: openni_tracker
    TF translations -> ``from_openni`` -> a ``SkeletonSource`` (its handedness policy and
    counters), with the frames lost and the hand occluded as before."""
    from ergoglove.ergonomics.skeleton import MirroredSkeletonError
    from ergoglove.sim.sensors import TrackerSource

    loop = _loop("human_only")
    cam = loop.sensors.camera
    loop.advance(4.0)  # the worker standing: the calibration reads the camera this way
    src = cam.source()
    assert isinstance(src, TrackerSource) and src.live
    assert src.stats.frames == cam.frames_made - cam.frames_dropped > 100
    assert src.stats.mirrored == 0
    # A mirrored frame (the labels of the two sides exchanged, as a tracker in mirror mode
    # publishes them) is refused by the source's default policy, as from any live camera.
    t = np.array([loop.t])
    e, w = np.array([[0.0, 0.1, -0.3]]), np.array([[0.0, 0.35, -0.3]])
    (ts, tf), = cam.publish(t, e, w) or cam.publish(t + 0.04, e, w)
    swap = {k: tf[k.replace("left", "@").replace("right", "left").replace("@", "right")]
            for k in tf}
    src.publish([(ts, swap)])
    try:
        src.drain()
    except MirroredSkeletonError:
        pass
    else:
        raise AssertionError("a mirrored frame passed the source")
    assert src.stats.mirrored == 1


def test_a_holding_robot_is_stepped_once_a_block_not_at_every_input() -> None:
    """The robot's controller ticks at its control rate while it moves; while it holds
    nothing changes, so it is only brought to the loop's clock at a block's end (it was
    stepped at every glove sample and camera frame: 130 steps a second)."""
    loop = _loop("human_only")
    loop.advance(4.0)
    blocks = round(4.0 / loop.config.block_s)
    assert loop.ticks == blocks
    assert loop.robot.now() == loop.t == 4.0  # one clock at the block's end

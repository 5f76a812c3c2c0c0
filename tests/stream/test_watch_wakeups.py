"""The stream's own thread (the watch thread, when the transport's read thread decodes)
looks at a fresh stream only when it could first turn stale: each wake-up that falls in
a sample's decision takes the GIL from the read thread (issue 18's host-added tail), so
it must not wake every ``poll_interval`` while samples flow - and must still see the
stream turn stale."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

from ergoglove.stream import GloveStream
from ergoglove.transport import HandedTransport

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_read_thread_path import OFF, frame  # noqa: E402 - the read thread's own frames


def test_watch_wait_is_the_first_time_a_fresh_stream_could_turn_stale() -> None:
    tr = HandedTransport()
    st = GloveStream(tr, synchronised=True, stale_after=0.1, poll_interval=0.01)
    assert st._watch_wait(5.0) == 0.01  # no state yet: every poll_interval
    st._stale_state = False
    st.tracker.last_valid_host[:] = [10.0, 10.02]
    assert st._watch_wait(10.03) == 10.0 + 0.1 - 10.03  # the older sensor's time
    st.tracker.last_valid_host[:] = [10.05, 10.0]
    assert st._watch_wait(10.03) == 10.0 + 0.1 - 10.03
    assert st._watch_wait(10.095) == 0.01  # never sooner than poll_interval
    st.tracker.last_valid_host[:] = [10.0, None]  # a sensor never valid
    assert st._watch_wait(10.03) == 0.01
    st._stale_state = True  # stale: turning fresh is the read thread's, polled here too
    st.tracker.last_valid_host[:] = [10.0, 10.0]
    assert st._watch_wait(10.03) == 0.01


def test_watch_thread_sleeps_while_samples_flow_and_still_sees_them_stop() -> None:
    tr = HandedTransport()
    st = GloveStream(tr, synchronised=True, stale_after=0.1, poll_interval=0.01)
    looks: list[str] = []
    check = st._check_stale

    def counted(now: float) -> None:
        looks.append(threading.current_thread().name)
        check(now)

    st._check_stale = counted  # type: ignore[method-assign]
    became = threading.Event()
    st.add_stale_callback(lambda v: became.set() if v else None)
    st.start()
    try:
        for i in range(60):  # 0.6 s of samples at 100 Hz
            tr.hand(frame(i))
            time.sleep(0.01)
        watched = looks.count("glove-stream")
        # one look per stale_after at most (+ the first poll and a late one); polling
        # every poll_interval would be ~60
        assert watched <= 12, f"the watch thread looked {watched} times in 0.6 s"
        for i in range(60, 160):  # the forearm gone: the watch thread reports it
            tr.hand(frame(i, forearm=OFF))
            if became.wait(0.01):
                break
        assert became.is_set(), "the stream never turned stale"
    finally:
        st.close()

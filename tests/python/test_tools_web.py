"""tsc-web's replay clock, without a browser (the page itself is tested in tests/interop)."""
import time

import can

from tsc_tools import fixture, web


def test_replay_clock_never_runs_ahead_of_the_frames_played(tmp_path):
    """A replay that falls behind (here: each frame takes 2 ms to take in, at 1000x) must not
    report robots lost: its clock waits for the frames it has not played yet."""
    run = fixture.write_run(tmp_path / "run", duration_s=6.0)
    frames = list(can.LogReader(str(run / "bus.log")))
    view = web.View(None, "replay")
    server = web.Server(view, replay=str(run / "bus.log"), speed=1000.0)
    feed, ahead, fed = view.feed, [], []

    def slow_feed(msg):
        k = len(fed)  # msg is frames[k]; the clock may be past it, never past the next one
        next_t = frames[min(k + 1, len(frames) - 1)].timestamp
        if view.now() > next_t + 1e-9:
            ahead.append((view.now(), next_t))
        if len(fed) % 20 == 0:
            view.check_losses()
        time.sleep(0.002)
        fed.append(msg)
        feed(msg)

    view.feed = slow_feed
    server.play()
    assert view.finished and len(fed) == len(frames)
    assert not ahead, f"{len(ahead)} frames played after the page's clock had passed the next one, e.g. {ahead[0]}"
    assert [e for e in view.events if e["kind"] == "loss"] == []
    assert view.now() == frames[-1].timestamp  # finished: the clock stops at the last frame

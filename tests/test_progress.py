"""A long phase says how far it is, a short one says nothing (quadmpc.engine.progress).

The heartbeat is a rate limit on a clock: the tests drive it with a fake
clock (exact), and the threaded form with short periods (a line must come
within a generous margin, none for a block that ends at once).
"""

from __future__ import annotations

import time

import numpy as np

import quadmpc.engine.progress as progress
import quadmpc.quadrotor.sim as sim
from quadmpc.engine.progress import Heartbeat, chunks, during
from quadmpc.quadrotor.references import Lissajous


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_heartbeat_is_quiet_first_then_at_most_once_per_period():
    clock, lines = FakeClock(), []
    beat = Heartbeat("sampling the reference at 10 instants", log=lines.append, clock=clock)
    for dt in (0.2, 0.5, 0.29):  # within QUIET_S = 1 s of the start: nothing
        clock.now += dt
        beat(1, 10)
    assert lines == []
    clock.now += 0.02  # 1.01 s in
    beat(5, 10)
    assert lines == ["sampling the reference at 10 instants (50 %), 1 s ..."]
    clock.now += 0.5  # within EVERY_S of the last line
    beat(6, 10)
    assert len(lines) == 1
    clock.now += 0.6
    beat()
    assert lines[-1] == "sampling the reference at 10 instants, 2 s ..." and beat.lines == 2


def test_chunks_cover_the_items_once():
    assert chunks(5, 2) == [(0, 2), (2, 4), (4, 5)]
    assert chunks(4, 4) == [(0, 4)] and chunks(0, 3) == [(0, 0)]


def test_during_ticks_from_a_thread_while_the_block_runs_and_not_for_a_short_block(monkeypatch):
    monkeypatch.setattr(progress, "QUIET_S", 0.05)
    monkeypatch.setattr(progress, "EVERY_S", 0.05)
    lines: list[str] = []
    with during("writing improved.npz", log=lines.append):
        time.sleep(0.6)  # a long opaque call
    assert lines and all(line.startswith("writing improved.npz, ") for line in lines)
    n = len(lines)
    time.sleep(0.2)
    assert len(lines) == n  # the thread ended with the block
    quiet: list[str] = []
    with during("writing a short file", log=quiet.append):
        pass
    assert quiet == []


def test_a_long_reference_is_sampled_in_pieces_with_the_same_bits(monkeypatch):
    """Reference: one evaluate() of all instants; exact (tolerance 0)."""
    monkeypatch.setattr(sim, "_SAMPLE_CHUNK", 7)
    ref = Lissajous()
    times = 0.1 * np.arange(50)
    whole = ref.evaluate(times)
    pieces = sim._sample_reference(ref, times)
    for name in ("p", "v", "a", "yaw"):
        assert np.array_equal(getattr(whole, name), getattr(pieces, name)), name


def test_write_track_says_the_figures_at_once_after_files_that_were_reported(tmp_path, monkeypatch, caplog):
    # Reference: the rule of write_track. Quiet and line periods shortened to 50 ms and a CSV write slowed
    # to 0.4 s, so that the file phase is reported: the figures' line then comes at once (before any
    # figure is drawn), not after the heartbeat's quiet period. Generous margin: 0.4 s is 8 periods.
    import logging

    import quadmpc.quadrotor.results as results
    from quadmpc.experiments.config import TrackSettings
    from quadmpc.experiments.track import TrackRun, write_track
    from tests.test_plotting import make_result

    monkeypatch.setattr(progress, "QUIET_S", 0.05)
    monkeypatch.setattr(progress, "EVERY_S", 0.05)
    real_csv = results.save_csv

    def slow_csv(result, path):
        time.sleep(0.4)
        return real_csv(result, path)

    drawn = []
    monkeypatch.setattr(results, "save_csv", slow_csv)
    import quadmpc.experiments.plotting as plotting

    monkeypatch.setattr(plotting, "write_figures", lambda *a, **k: drawn.append(list(caplog.messages)) or [])
    run = TrackRun(settings=TrackSettings(), results={"improved": make_result()})
    with caplog.at_level(logging.INFO, logger="quadmpc"):
        write_track(run, tmp_path / "out", {"runs": {}})
    assert any(m.startswith("writing improved.csv") for m in drawn[0]), drawn
    assert drawn[0][-1] == "drawing the figures of 1 run(s) ...", drawn

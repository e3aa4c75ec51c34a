"""Long calls release the GIL and stop on Ctrl-C without leaving anything half-written."""

from __future__ import annotations

import _thread
import signal
import threading
import time

import pytest

import wsdensity
from conftest import HALF

# Sampling the paper's manipulator runs at ~1e8 samples/s on two cores: this is seconds of work.
LONG = 3_000_000_000


def test_gil_released_during_a_long_call(paper):
    result = {}

    def work():
        t = time.perf_counter()
        result["d"] = wsdensity.sample(paper, 20_000_000, 1)
        result["seconds"] = time.perf_counter() - t

    worker = threading.Thread(target=work)
    worker.start()
    # Python keeps running in this thread while the worker computes.
    ticks = 0
    start = time.perf_counter()
    while worker.is_alive():
        ticks += 1
        time.sleep(0.001)
    elapsed = time.perf_counter() - start
    worker.join()
    assert result["d"].metadata["samples"] == 20_000_000
    # With the GIL held this loop would make no progress until the call returned (one tick);
    # released, it ticks about once a millisecond while the call runs (~0.1 s on 2 idle cores).
    assert result["seconds"] > 0.02, result
    assert ticks >= 10 and ticks > 0.2 * elapsed / 0.001, (ticks, elapsed)


def test_two_threads_compute_at_once(half):
    out = [None, None]

    def work(i):
        out[i] = wsdensity.enumerate(half)

    ts = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert out[0].mass == out[1].mass == pytest.approx(64**4, rel=1e-12)


@pytest.fixture(autouse=True)
def python_handles_sigint():
    """Ctrl-C raises KeyboardInterrupt, also where SIGINT was ignored at start-up (a command
    run in the background by a non-interactive shell, as CI may): `_thread.interrupt_main`
    does nothing while SIGINT is ignored."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def interrupt_after(seconds):
    timer = threading.Timer(seconds, _thread.interrupt_main)
    timer.start()
    return timer


def test_ctrl_c_interrupts_a_long_call(paper):
    timer = interrupt_after(0.3)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        wsdensity.sample(paper, LONG, 1)
    elapsed = time.perf_counter() - start
    timer.join()
    # ~30 s of work stopped within a block of samples after the signal.
    assert elapsed < 3.0, elapsed
    # The library works normally afterwards (the cancelled work is gone).
    assert wsdensity.sample(paper, 1000, 1).metadata["samples"] == 1000


def test_ctrl_c_interrupts_workspace_and_fit(paper, half):
    # Five truss modules: 64^5 ≈ 1.1e9 frames to fit, checked for Ctrl-C every 2M frames.
    five = wsdensity.Manipulator.from_toml(HALF.read_text().replace("count = 4", "count = 5"))
    for call in [
        lambda: wsdensity.workspace(paper, "sample", samples=LONG),
        lambda: wsdensity.fit(five, 4),
    ]:
        timer = interrupt_after(0.3)
        start = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            call()
        timer.join()
        assert time.perf_counter() - start < 5.0


def test_interrupted_save_writes_nothing(tmp_path, paper):
    d = wsdensity.workspace(paper.with_grid(dx=0.005, dy=0.005), "sample", samples=10_000)
    out = tmp_path / "out"
    timer = interrupt_after(0.05)
    saved = False
    try:
        d.save(out)
        saved = True
        time.sleep(1.0)  # if save finished first, the interrupt lands here
    except KeyboardInterrupt:
        pass
    timer.join()
    names = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert not [n for n in names if ".tmp-" in n], names
    if saved:
        assert names == ["density.json", "density.npy", "theta.png", "xy.png"]
    else:
        assert names == [], names

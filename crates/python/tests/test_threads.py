"""Long calls release the GIL, and Ctrl-C stops them at the next sample."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time

import tddob
from conftest import PANDA, PAPER


def test_two_runs_overlap_in_time():
    """A short run started while a long one is in progress, on another thread, ends first:
    with the GIL held for a whole run it could not even start before the long one ended."""
    long_done = threading.Event()
    long_started = threading.Event()
    result = {}

    def long_run():
        long_started.set()
        t0 = time.perf_counter()
        result["long"] = tddob.run(PANDA, set={"duration": 40.0})
        result["long_span"] = (t0, time.perf_counter())
        long_done.set()

    def short_run():
        t0 = time.perf_counter()
        result["short"] = tddob.run(PAPER)
        result["short_span"] = (t0, time.perf_counter())
        result["long_running_when_short_ended"] = not long_done.is_set()

    a = threading.Thread(target=long_run)
    a.start()
    long_started.wait()
    time.sleep(0.2)  # well inside the long run's call (it takes over a second)
    ticks = 0
    b = threading.Thread(target=short_run)
    b.start()
    # The main thread runs Python code meanwhile, too.
    while b.is_alive():
        ticks += 1
        time.sleep(0.001)
    b.join()
    a.join()
    assert len(result["long"]) == 40000 and len(result["short"]) == 1000
    assert result["long_running_when_short_ended"], result
    (a0, a1), (b0, b1) = result["long_span"], result["short_span"]
    assert a0 < b0 < b1 < a1
    assert ticks > 0


SCRIPT = textwrap.dedent(
    """
    import os, signal, sys, threading, time
    import tddob
    panda, paper = sys.argv[1], sys.argv[2]

    def interrupt_after(seconds):
        threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT)).start()

    interrupt_after(0.5)
    t0 = time.perf_counter()
    try:
        tddob.run(panda, set={"duration": 300.0})
        print("run: finished")
    except KeyboardInterrupt:
        print(f"run: interrupted after {time.perf_counter() - t0:.2f} s")
    # The interrupt is cleared: the next run goes to its end.
    print("next run:", len(tddob.run(paper)))
    e = tddob.Experiment(panda, set={"duration": 300.0})
    interrupt_after(0.5)
    try:
        e.run()
        print("experiment: finished")
    except KeyboardInterrupt:
        k = e.k
        print("experiment: interrupted", 0 < k < e.steps)
    # ... and it can go on stepping from where it stopped.
    rows = e.run(10)
    print("experiment: went on", e.k == k + 10 and len(rows["t"]) == 10)
    """
)


def test_ctrl_c_interrupts_a_run_and_is_cleared_after(tmp_path):
    script = tmp_path / "interrupt.py"
    script.write_text(SCRIPT)
    p = subprocess.run([sys.executable, str(script), str(PANDA), str(PAPER)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("run: interrupted after"), p.stdout
    assert float(lines[0].split()[-2]) < 5.0
    assert lines[1:] == ["next run: 1000", "experiment: interrupted True", "experiment: went on True"], p.stdout

"""Long calls release the GIL, and Ctrl-C stops them at the next sample."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time

import tddob
from conftest import PANDA, PAPER, ROOT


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


def test_sigterm_ends_a_run_with_its_outputs_and_exit_143(tmp_path):
    # As the CLI: the run stops at the next sample, writes its folder (no staging folder is
    # left), and the process exits 143.
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    script = (
        "import tddob\n"
        f"tddob.run({str(ROOT / 'scenes/paper-rapier/plant2-damped.toml')!r}, "
        f"set={{'duration': 1000}}, out={str(out)!r})\n"
    )
    child = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while time.time() < deadline and not any(
        (p / "trajectory.csv").is_file() for p in tmp_path.iterdir() if p.is_dir()
    ):
        time.sleep(0.05)
    time.sleep(0.2)
    child.send_signal(signal.SIGTERM)
    child.wait(timeout=60)
    assert child.returncode == 143, child.stderr.read().decode()
    assert (out / "trajectory.csv").is_file() and (out / "metrics.json").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["run"], list(tmp_path.iterdir())


ANALYSIS = textwrap.dedent(
    """
    import os, signal, sys, threading, time
    import tddob
    panda = sys.argv[1]
    threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    t0 = time.perf_counter()
    try:
        # 1000 configurations of a Panda with a 50-sample actuation delay: many seconds.
        tddob.analyze(panda, set={"sensors.actuation_delay": 50}, samples=1000)
        print("analysis: finished")
    except KeyboardInterrupt:
        print(f"analysis: interrupted after {time.perf_counter() - t0:.2f} s")
    """
)


def test_ctrl_c_ends_an_analysis_at_once(tmp_path):
    script = tmp_path / "analysis.py"
    script.write_text(ANALYSIS)
    p = subprocess.run([sys.executable, str(script), str(PANDA)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    line = p.stdout.strip()
    assert line.startswith("analysis: interrupted after"), p.stdout
    assert float(line.split()[-2]) < 3.0, line


ONE_THREAD = textwrap.dedent(
    """
    import os, signal, sys, threading, time
    import tddob
    panda = sys.argv[1]
    rows = {}

    def worker():
        # Long enough to be under way when Ctrl-C comes, and to go on after it.
        rows["worker"] = len(tddob.run(panda, set={"duration": 60.0}))

    t = threading.Thread(target=worker)
    t.start()
    time.sleep(0.2)
    threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    try:
        tddob.run(panda, set={"duration": 300.0})
        print("main: finished")
    except KeyboardInterrupt:
        print("main: interrupted", t.is_alive())
    t.join()
    print("worker:", rows.get("worker"))
    """
)


def test_ctrl_c_stops_the_call_of_the_thread_it_reaches_only(tmp_path):
    # Python runs signal handlers in the main thread: its call stops, with its own stop
    # token; the other thread's run, under way when the signal came, goes to its end.
    script = tmp_path / "one_thread.py"
    script.write_text(ONE_THREAD)
    p = subprocess.run([sys.executable, str(script), str(PANDA)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == ["main: interrupted True", "worker: 60000"], p.stdout

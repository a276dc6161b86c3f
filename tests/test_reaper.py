"""The CLI's child watcher: a SIGKILLed radarflow process leaves no helper process running."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import psutil
import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="process-group semantics tested on Linux")

# a stand-in for the CLI: starts the watcher, then a long-lived child (as Prefect starts its server),
# prints both pids and waits to be killed
PARENT = textwrap.dedent(
    """
    import subprocess, sys, time
    from radarflow.flows.reaper import watch_children
    w = watch_children()
    again = watch_children()
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    print(w.pid, child.pid, again is None, flush=True)
    time.sleep(600 if sys.argv[1] == "hang" else 0.8)
    if sys.argv[1] == "clean":
        child.terminate(); child.wait()
    """
)


def _wait_gone(pid: int, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            p = psutil.Process(pid)
            if p.status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.1)
    return False


def _start(mode: str):
    proc = subprocess.Popen([sys.executable, "-c", PARENT, mode], stdout=subprocess.PIPE, text=True)
    watcher, child, once = proc.stdout.readline().split()
    return proc, int(watcher), int(child), once


def test_sigkill_of_the_parent_stops_its_children():
    proc, watcher, child, once = _start("hang")
    assert once == "True"  # a second call starts nothing
    assert psutil.Process(child).is_running()
    time.sleep(1.2)  # more than one poll, so the watcher has noted the child
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _wait_gone(child, 15), "the orphaned child is still running"
    assert _wait_gone(watcher, 15), "the watcher did not exit"


def test_a_clean_exit_leaves_no_watcher_and_stops_nothing_else():
    bystander = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        proc, watcher, child, _ = _start("clean")
        assert proc.wait(timeout=30) == 0
        assert _wait_gone(watcher, 15)
        assert _wait_gone(child, 1)
        assert bystander.poll() is None  # not a descendant of the watched process: untouched
    finally:
        bystander.kill()
        bystander.wait()


def test_workers_and_threads_start_no_watcher():
    code = textwrap.dedent(
        """
        import threading
        from radarflow.flows.reaper import watch_children
        out = []
        t = threading.Thread(target=lambda: out.append(watch_children()))
        t.start(); t.join()
        print(out[0] is None)
        """
    )
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "True"


# a stand-in for the CLI whose child daemonizes at once: the shell exits and leaves `sleep` to init
# before the watcher's first poll, so only the environment tag can find it
ORPHANING_PARENT = textwrap.dedent(
    """
    import subprocess, sys, time
    from radarflow.flows.reaper import watch_children
    w = watch_children()
    out = subprocess.run(["sh", "-c", "sleep 600 >/dev/null 2>&1 & echo $!"], capture_output=True, text=True)
    print(w.pid, out.stdout.strip(), flush=True)
    time.sleep(600)
    """
)


def test_a_child_orphaned_before_the_first_poll_is_stopped_too():
    proc = subprocess.Popen([sys.executable, "-c", ORPHANING_PARENT], stdout=subprocess.PIPE, text=True)
    watcher, daemon = map(int, proc.stdout.readline().split())
    try:
        assert psutil.Process(daemon).ppid() != proc.pid  # orphaned: not a descendant any more
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert _wait_gone(daemon, 15), "the daemonized child is still running"
        assert _wait_gone(watcher, 15), "the watcher did not exit"
    finally:
        try:
            psutil.Process(daemon).kill()
        except psutil.NoSuchProcess:
            pass

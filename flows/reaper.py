"""Stop this process's helper processes when it is killed outright (``kill -9``, the OOM killer).

A flow run without ``PREFECT_API_URL`` starts Prefect's ephemeral API server, a ``uvicorn`` child
process that Prefect stops in an ``atexit`` hook.  A SIGKILL runs no hook, so the server was left
running for ever (measured 2026-12-21: the dask workers of a killed ``sweep run`` exit, since they watch
their parent, but the server survived, reparented to init, holding its port and the SQLite file that
the next run opens).  Linux's ``PR_SET_PDEATHSIG`` is no fix: it fires when the *thread* that started the
child exits, and Prefect may start the server from a short-lived thread.

So the CLI starts one small watcher process in its own session: while the CLI lives, the watcher notes
its descendants twice a second; once the CLI is gone it terminates the noted ones still running (psutil
compares start times, so a reused pid is never hit), and kills those that do not exit within 5 s.
A normal exit or Ctrl-C leaves nothing for it to do.  A child started and orphaned within one poll
(0.5 s) is missed.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import threading

POLL_S = 0.5
GRACE_S = 5.0
_started: list[subprocess.Popen] = []


def watch_children() -> subprocess.Popen | None:
    """Start the watcher for this process, once; ``None`` in worker processes and when already started.

    Only the CLI's own process starts one: dask and multiprocessing workers (whose parent is alive and
    has its own watcher) and non-main threads do not.
    """
    if _started:
        return None
    if multiprocessing.parent_process() is not None or threading.current_thread() is not threading.main_thread():
        return None
    proc = subprocess.Popen(  # noqa: S603 - our own interpreter and module
        [sys.executable, "-m", "radarflow.flows.reaper", str(os.getpid())],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,  # Ctrl-C to the terminal's process group does not reach it
        close_fds=True,
    )
    _started.append(proc)
    return proc


def reap(parent_pid: int, *, poll_s: float = POLL_S, grace_s: float = GRACE_S) -> list[int]:
    """Wait for ``parent_pid`` to end, then stop the descendants it had; returns the pids stopped."""
    import psutil

    me = os.getpid()
    try:
        parent = psutil.Process(parent_pid)
    except psutil.NoSuchProcess:
        return []
    seen: dict[int, psutil.Process] = {}
    while True:
        try:
            if parent.status() == psutil.STATUS_ZOMBIE:
                break
            for child in parent.children(recursive=True):
                if child.pid != me:
                    seen.setdefault(child.pid, child)
        except psutil.NoSuchProcess:
            break
        if not parent.is_running():
            break
        psutil.wait_procs([parent], timeout=poll_s)
    left = [p for p in seen.values() if p.is_running()]  # is_running compares the start time too
    for p in left:
        try:
            p.terminate()
        except psutil.Error:
            pass
    _, alive = psutil.wait_procs(left, timeout=grace_s)
    for p in alive:
        try:
            p.kill()
        except psutil.Error:
            pass
    return [p.pid for p in left]


if __name__ == "__main__":  # pragma: no cover - run as the watcher process
    reap(int(sys.argv[1]))

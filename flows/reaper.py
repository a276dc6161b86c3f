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
A normal exit or Ctrl-C leaves nothing for it to do.

A child started and orphaned between two polls (a daemon that double-forks, or one started in the
last 0.5 s before the kill) is never noted as a descendant.  So the CLI also puts a tag naming itself
(pid and start time) in its environment before it starts anything; every process it starts inherits
it, and once the CLI is gone the watcher stops the processes whose environment carries the tag as
well.  A process that clears its environment and is orphaned within one poll is still missed.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import threading

POLL_S = 0.5
GRACE_S = 5.0
TAG_VAR = "RADARFLOW_REAPER_TAG"
_started: list[subprocess.Popen] = []


def _tag(pid: int) -> str:
    """The environment tag of the process ``pid``: its pid and start time (unique even if the pid is reused)."""
    import psutil

    return f"{pid}:{psutil.Process(pid).create_time():.3f}"


def watch_children() -> subprocess.Popen | None:
    """Start the watcher for this process, once; ``None`` in worker processes and when already started.

    Only the CLI's own process starts one: dask and multiprocessing workers (whose parent is alive and
    has its own watcher) and non-main threads do not.
    """
    if _started:
        return None
    if multiprocessing.parent_process() is not None or threading.current_thread() is not threading.main_thread():
        return None
    tag = os.environ[TAG_VAR] = _tag(os.getpid())  # inherited by everything this process starts from now on
    proc = subprocess.Popen(  # noqa: S603 - our own interpreter and module
        [sys.executable, "-m", "radarflow.flows.reaper", str(os.getpid()), tag],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,  # Ctrl-C to the terminal's process group does not reach it
        close_fds=True,
    )
    _started.append(proc)
    return proc


def reap(
    parent_pid: int, tag: str | None = None, *, poll_s: float = POLL_S, grace_s: float = GRACE_S,
) -> list[int]:
    """Wait for ``parent_pid`` to end, then stop the descendants it had; returns the pids stopped.

    ``tag`` is the parent's environment tag (``_tag``), passed by the parent because it may be gone
    before this process has started.
    """
    import psutil

    me = os.getpid()
    seen: dict[int, psutil.Process] = {}
    try:
        parent = psutil.Process(parent_pid)
        if tag is None:
            tag = _tag(parent_pid)
        elif _tag(parent_pid) != tag:  # the parent is gone and its pid reused
            parent = None
    except psutil.NoSuchProcess:
        parent = None
    while parent is not None:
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
    for p in _tagged(tag, me) if tag else []:
        seen.setdefault(p.pid, p)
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


def _tagged(tag: str, me: int) -> list:
    """The running processes whose environment carries ``tag`` (this user's; others cannot be read)."""
    import psutil

    found = []
    for p in psutil.process_iter():
        if p.pid == me:
            continue
        try:
            if p.environ().get(TAG_VAR) == tag:
                found.append(p)
        except (psutil.Error, OSError):
            continue
    return found


if __name__ == "__main__":  # pragma: no cover - run as the watcher process
    reap(int(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else None)

"""When the simulation may fork a worker process beside the caller (the exoskeleton's second
camera, ``tracking.sim.exo_render_worker``; the live patient's sensor models,
``tracking.sim.live_patient_worker``), and what a forked worker does first.

Lessons of the render worker, shared by both: fork (no pickling of PyBullet or spline
state) only where it is safe (one Python thread: a fork beside other threads can copy
their locks held; not inside a daemonic process, which may not have children; a second
CPU to run on); the child resets the signal handlers it inherited (pygame turns SIGTERM
into a quit event, so a child would ignore ``terminate()``); every pipe is one-way and its
write end held by one process only, so a peer that dies ends the other's reads (EOF)
instead of leaving it waiting.
"""
from __future__ import annotations


def can_fork_worker(cpus: int | None = None, python_threads: int | None = None,
                    daemon: bool | None = None) -> bool:
    """Whether a worker process should be forked: at least two CPUs usable by this process,
    only the main Python thread running and not inside a daemonic process. The arguments
    default to this process's own figures."""
    import multiprocessing as mp
    import os
    import threading

    if cpus is None:
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if python_threads is None:
        python_threads = threading.active_count()
    if daemon is None:
        daemon = mp.current_process().daemon
    return cpus >= 2 and python_threads == 1 and not daemon and "fork" in mp.get_all_start_methods()


def reset_inherited_signals() -> None:
    """In a forked child: SIGTERM ends it (the default), Ctrl-C goes to the parent, which
    stops its workers."""
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def stop_process(process, grace_s: float = 1.0) -> None:
    """End a worker process: SIGTERM, then SIGKILL if it is still alive after ``grace_s``
    (a worker blocked on a full pipe when its consumer stopped early)."""
    if process.is_alive():
        process.terminate()
    process.join(timeout=grace_s)
    if process.is_alive():
        process.kill()
        process.join(timeout=5)

"""Rendering one camera of the simulated exoskeleton in a forked process, while the
source's own process renders the other: the two TinyRenderer images of a frame in
parallel (TinyRenderer is ~60 % of the optical loop). The child renders from a copy of the
session's ``ExoRenderer`` (fork: no pickling; ``in_forked_process`` drops the parent's
PyBullet clients), with the camera's own noise stream, so its images are those of serial
rendering (tested). Whether to fork at all: ``tracking.sim.fork_worker.can_fork_worker``.
"""
from __future__ import annotations

from tracking.sim.exo_renderer import ExoRenderer
from tracking.sim.fork_worker import reset_inherited_signals, stop_process


class RenderWorker:
    """One camera rendered in a forked process (its own PyBullet client) while the
    iteration renders the other: the two TinyRenderer images of a frame in parallel, one
    worker per iteration. Frames come through a one-way pipe whose write end only the
    worker holds, so a worker that dies, even in the middle of a frame, ends the stream
    (EOF) instead of leaving it waiting; one that is alive but silent for ``timeout_s`` is
    stopped and reported. The pipe's buffer keeps the worker about a frame ahead."""

    def __init__(self, renderer: ExoRenderer, camera_id: str, n: int, timeout_s: float = 60.0):
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self.camera_id, self.timeout_s = camera_id, timeout_s
        self.frames, sink = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_render_worker, args=(renderer, camera_id, n, sink, self.frames),
                                   daemon=True)
        self.process.start()
        sink.close()

    def frame(self, i: int):
        """RGB and depth of frame i; raises RuntimeError if the worker failed, died or stalled."""
        import time

        where = f"simulated exoskeleton: the {self.camera_id} render worker"
        if self.frames is None:
            raise RuntimeError(f"{where} was stopped (the source was closed) before frame {i}")
        deadline = time.monotonic() + self.timeout_s
        while not self.frames.poll(0.5):
            if not self.process.is_alive():
                break  # its pipe end is closed: recv reports EOF
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"{where} sent nothing for {self.timeout_s:g} s (frame {i}); stopped it")
        try:
            item = self.frames.recv()
        except (EOFError, OSError):
            self.process.join(timeout=1.0)
            raise RuntimeError(f"{where} exited (exit code {self.process.exitcode}) before frame {i}") from None
        if isinstance(item, str):
            raise RuntimeError(f"{where} failed at frame {i}:\n{item}")
        return item

    def stop(self) -> None:
        """Close the pipe and end the worker: SIGTERM, then SIGKILL if it is still alive after
        a second (a worker blocked on its full pipe when the consumer stopped early)."""
        if self.frames is not None:
            self.frames.close()
            self.frames = None
        stop_process(self.process)


def _render_worker(renderer: ExoRenderer, camera_id: str, n: int, sink, parent_end) -> None:
    """The child: frames 0..n-1 of ``camera_id`` into ``sink``, or the traceback of a failure."""
    import traceback

    reset_inherited_signals()  # pygame's SIGTERM handler would make it ignore ``terminate()``

    parent_end.close()  # only the parent reads
    renderer = renderer.in_forked_process()
    try:
        for i in range(n):
            sink.send(renderer.render_camera(camera_id, i))
    except (BrokenPipeError, OSError):  # the parent stopped reading: done
        return
    except Exception:  # the parent raises it with the frame number
        sink.send(traceback.format_exc())

"""The live virtual patient's sensor models in a worker process, so that the game's frames
do not pay for them (a chunk of readings costs ~10 ms every 50 ms of play).

``LivePatientProcess`` is what the game steers (``game.sources.SteeredPatient``) and polls
(``tracking.hal.LiveSource``). At the first input (in the game's main thread, once the
thread that opened the session is gone) the child is forked with the session's
``LivePatientSource`` (no pickling) where ``tracking.sim.fork_worker.can_fork_worker``
allows, else the source runs inline, in the caller's process, through the same code. The
protocol, over two one-way pipes whose write ends one process each holds:

- commands, parent to child: ``(t, target, lean)`` per game step (``push_input``'s
  arguments, the target as a tuple of floats or None); EOF (the parent closed or died) ends the child;
- readings, child to parent: after an input that made readings final, the number of
  inputs taken so far and the ``LiveChunk`` list computed (nothing after an input that made
  none: ``LivePatientSource.push_input``), or the traceback (str) of a failure; EOF (the child
  died) is a lost device. At most ``MAX_UNANSWERED`` inputs are in the command pipe (the
  rest wait in the parent), so the game never blocks on a full pipe.

The child does what the in-process source does after each input, in the same order, so
the readings are those of ``LivePatientSource`` for the same input sequence (tested); only
their arrival is later. ``poll`` releases the readings received up to the newest input
time (as a paced feed would) and waits for the child only when it is more than
``MAX_LAG_S`` behind: a child that keeps up but is a frame or two late under load costs
the game's frame nothing (its readings are taken late). A child silent for ``STALL_S``
while it is awaited is a stalled device: its streams are reported lost (``events``,
``health``), the inputs are kept and sent once it answers again (the readings are the
same, late; the stream guard refuses those too stale to judge). A
child that exits or fails ends the source for that fault (``ended``, ``end_reason``) once
what it sent is out. ``close`` ends the child: EOF, then SIGTERM and SIGKILL after 1 s.

``open_live_patient`` is the registry's "live-patient".

Times: s on the samples' clock (the game time plus the first sample's time).
"""
from __future__ import annotations

import select
import time
import traceback
from collections import deque

import numpy as np

from tracking.hal import StreamState, StreamStatus, polled_samples
from tracking.sim.fork_worker import can_fork_worker, reset_inherited_signals, stop_process
from tracking.sim.live_patient import TAU_S, LivePatientSource, LiveTruth, chunk_samples

# s the readings may trail the newest input before poll waits for the child: well past the
# source's own trail (MIN_CHUNK_S and a step, 0.04 s), so that a game in real time never
# waits for a child that keeps up (a frame or two late under load), and below the tracker's
# lost timeout (0.3 s), so that a game faster than real time (tests) waits rather than
# seeing its streams lost
MAX_LAG_S = 0.2
STALL_S = 3.0  # s of silence of an awaited child before its streams are lost (load starves it for ~1 s)
MAX_UNANSWERED = 200  # inputs (~60 B each) in the command pipe at most: within its 64 KiB buffer
STREAMS = ("imu", "robot")


class LivePatientProcess:
    """The live patient (``LivePatientSource``, built by the caller) run in a forked child
    (``worker`` True; None: where one may be forked at the first input; False: inline).
    info, path: the source's; truth: a ``LiveTruth`` grown from the chunks; process: the
    child once forked, else None."""

    def __init__(self, source: LivePatientSource, worker: bool | None = None):
        self._source, self._worker = source, worker
        self.process = None
        self.info = source.info
        self.path = source.path
        self.truth = LiveTruth(source.truth.nominal_shoulder)
        self.events: list[StreamStatus] = []
        self.clock_offsets: list[tuple[float, str, float]] = []
        self._now = 0.0
        self._ready: deque = deque()  # samples received, not yet released (t > now)
        self._t_received = 0.0  # s, the newest reading received (none is due before the first, after 0)
        self._unsent: deque = deque()  # inputs held while the child is stalled
        self._sent = self._taken = 0  # inputs sent, inputs the child has taken (its last answer)
        self._closed = False
        self._health = {k: StreamState.WAITING for k in STREAMS}
        self._end_reason: str | None = None
        self._dead = False
        self._readings = self._commands = self._poller = None

    def _fork(self) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self._readings, sink = ctx.Pipe(duplex=False)
        inbox, self._commands = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_serve, args=(self._source, inbox, sink, self._readings, self._commands),
                                   daemon=True, name="live-patient")
        self.process.start()
        sink.close()  # the child holds the only write end of the readings, the parent of the commands
        inbox.close()
        # Connection.poll builds a selector per call (~0.1 ms); the game polls every step
        self._poller = select.poll()
        self._poller.register(self._readings.fileno(), select.POLLIN)

    def _readable(self, timeout_s: float) -> bool:
        """Whether the readings pipe has something (a message or EOF) within timeout_s s."""
        return bool(self._poller.poll(int(round(1000 * timeout_s))))

    # -- SteeredPatient --------------------------------------------------------------------
    def push_input(self, t: float, target: np.ndarray | None, lean: bool) -> None:
        """The input at source time t s (hand target (3,) m in R or None, lean), sent on."""
        if self._closed or self._dead:
            return
        if self._worker is None:
            self._worker = can_fork_worker()
        if self._worker and self.process is None:
            self._fork()
        self._now = max(self._now, float(t))
        target = None if target is None else np.asarray(target, dtype=float)
        if self.process is None:  # inline: the chunks now
            self._source.push_input(float(t), target, bool(lean))
            self._take((0, self._source.take_chunks()))
            return
        # the target as floats: a numpy array pickles at 4x the cost, every game step
        self._unsent.append((float(t), None if target is None else tuple(target.tolist()), bool(lean)))
        self._send()

    def _send(self) -> None:
        while self._unsent and not self._dead and self._sent - self._taken < MAX_UNANSWERED:
            try:
                self._commands.send(self._unsent[0])
            except (BrokenPipeError, OSError):  # the child is gone: its EOF says why (poll)
                self._unsent.clear()
                return
            self._unsent.popleft()
            self._sent += 1

    # -- LiveSource ------------------------------------------------------------------------
    @property
    def origin(self) -> float:
        return 0.0  # the samples' clock is the source's own: raw stamps are the times

    def now(self) -> float:
        return self._now

    @property
    def ended(self) -> bool:
        return self._closed or (self._dead and not self._ready)

    @property
    def end_reason(self) -> str | None:
        return self._end_reason if self.ended else None

    def health(self) -> dict[str, StreamState]:
        return dict(self._health)

    def poll(self) -> list:
        """The readings received up to the newest input time, waiting for the child only
        when it is more than MAX_LAG_S behind (at most STALL_S, then its streams are lost)."""
        if self._closed:
            return []
        self._receive(wait=False)
        self._send()  # what waited for the child's answers
        if self.process is not None and not self._dead and self._health["imu"] is not StreamState.LOST:
            deadline = time.monotonic() + STALL_S
            while self._t_received <= self._now - MAX_LAG_S and not self._dead:
                if time.monotonic() > deadline:
                    self._mark(StreamState.LOST, self._now)
                    break
                if self._receive(wait=True):  # silence is a stall, a child catching up is not
                    deadline = time.monotonic() + STALL_S
                self._send()
        out = []
        while self._ready and self._ready[0].t <= self._now:
            out.append(self._ready.popleft())
        if self._dead and not self._ready:
            self._mark(StreamState.LOST, self._now)
        return out

    def _receive(self, wait: bool) -> bool:
        """Take what the child sent (waiting up to 0.05 s for something when ``wait``);
        whether anything came."""
        if self._dead or self.process is None:
            return False
        got = False
        try:
            if wait and not self._readable(0.05):
                return False
            while self._readable(0):
                item = self._readings.recv()
                got = True
                if isinstance(item, str):  # the child failed: its traceback
                    self._die(f"the live virtual patient failed: {item.strip().splitlines()[-1]}", item)
                    return got
                self._take(item)
        except (EOFError, OSError):
            self.process.join(timeout=1.0)
            self._die(f"device lost: the live virtual patient's process ended (exit code {self.process.exitcode})")
        return got

    def _take(self, answer: tuple[int, list]) -> None:
        self._taken, chunks = answer
        for chunk in chunks:
            samples = chunk_samples(chunk)
            if not samples:
                continue
            if len(chunk.t_imu):
                self.truth.extend(chunk.t_imu, chunk.shoulder)
            self._ready.extend(samples)
            self._t_received = max(self._t_received, chunk.t_last)
            self._mark(StreamState.OK, samples[0].t)

    def _die(self, reason: str, detail: str | None = None) -> None:
        import sys

        if detail is not None:
            print(detail, file=sys.stderr)
        self._dead, self._end_reason = True, reason
        self._unsent.clear()

    def _mark(self, status: StreamState, t: float) -> None:
        for k in STREAMS:
            if self._health[k] is not status:
                self._health[k] = status
                self.events.append(StreamStatus(float(t), k, status))

    # -- SensorSource ----------------------------------------------------------------------
    def __iter__(self):
        """The readings as they come (each input pushed brings them), until the source ends."""
        return polled_samples(self, 0.002, lambda: self._closed)

    def close(self) -> None:
        """End the child (EOF on its commands; SIGTERM, then SIGKILL after 1 s)."""
        if self._closed:
            return
        self._closed = self._dead = True
        self._source.close()
        if self.process is not None:
            self._commands.close()
            stop_process(self.process)
            self._readings.close()


def _serve(source: LivePatientSource, inbox, sink, parent_readings, parent_commands) -> None:
    """The child: each input into ``source``, its chunks out, until the commands end."""
    reset_inherited_signals()
    parent_readings.close()  # only the parent reads the readings and writes the commands
    parent_commands.close()
    taken = 0
    try:
        while True:
            try:
                t, target, lean = inbox.recv()
            except EOFError:  # the game closed the source or ended
                return
            source.push_input(t, target, lean)
            taken += 1
            chunks = source.take_chunks()
            if chunks:
                sink.send((taken, chunks))
    except (BrokenPipeError, OSError):  # the parent stopped reading: done
        return
    except Exception:  # the parent ends the session with it
        sink.send(traceback.format_exc())


def open_live_patient(subject="S1", level="rectangle", seed: int = 0, arm_side: str | None = None,
                      smoothing_s: float = TAU_S, worker: bool | None = None):
    """The live virtual patient (``LivePatientSource``'s arguments) as a ``LivePatientProcess``:
    its sensor models in a worker process when ``worker`` (None: where one may be forked at
    the first input, ``can_fork_worker``), else inline."""
    return LivePatientProcess(LivePatientSource(subject, level, seed, arm_side, smoothing_s), worker)

"""The device emulator of an lsl chaos run as a process the run can hurt: started
(``python main.py publish``), killed (SIGKILL: no session-end marker, as a device losing
power), stopped and continued (SIGSTOP/SIGCONT: a device that hangs and then sends its
backlog), terminated at the end (SIGTERM: the emulator's own clean end).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from chaos.processes import ROOT, child_env

ROOT = Path(__file__).resolve().parent.parent
START_DELAY_S = 0.2  # the emulator's session time 0 is local_clock() + 0.2 s after it says "started"


def child_env() -> dict[str, str]:
    """The environment of the game and emulator processes: this checkout's code, no display,
    no audio device."""
    return {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy",
            "PYGAME_HIDE_SUPPORT_PROMPT": "1"}


class Emulator:
    """One ``python main.py publish`` process publishing ``session``'s streams.

    folder: its --out (truth, publish.json) and its stdout/stderr files; faults: a fault
    file or None; wait: s to wait for receivers (0: start at once); identity: publish's
    options that make it another device under the same stream names (``--device-session
    ID``, ``--source-id PREFIX``). ``t0`` is the
    monotonic time of its session time 0, once it said it started (``started``)."""

    def __init__(self, folder: Path, session: str, subject: str, profile: str, seed: int, level: str,
                 duration_s: float, faults: Path | None = None, wait_s: float = 60.0,
                 identity: tuple[str, ...] = ()):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, str(ROOT / "main.py"), "publish", "--subject", subject, "--profile", profile,
               "--seed", str(seed), "--level", level, "--duration", f"{duration_s:g}", "--out", str(self.folder),
               "--session", session, "--wait", f"{wait_s:g}", *identity]
        if faults is not None:
            cmd += ["--faults", str(faults)]
        self.command = cmd
        self.started = threading.Event()
        self.t0: float | None = None
        self.killed = False  # ended by the run (SIGKILL, or SIGTERM at the end): its exit is the run's doing
        self._stdout = open(self.folder / "publish.out", "w", encoding="utf-8")
        self._stderr = open(self.folder / "publish.err", "w", encoding="utf-8")
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=child_env(), stdout=subprocess.PIPE,
                                     stderr=self._stderr, text=True, start_new_session=True)
        self._reader = threading.Thread(target=self._read, name=f"emulator-{session}", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._stdout.write(line)
            self._stdout.flush()
            if " started (" in line and not self.started.is_set():
                self.t0 = time.monotonic() + START_DELAY_S
                self.started.set()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def _signal(self, sig: int) -> None:
        if self.alive():
            try:
                os.kill(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        self.killed = True
        self._signal(signal.SIGCONT)  # a stopped process dies on SIGKILL too, but say it plainly
        self._signal(signal.SIGKILL)
        self.proc.wait()

    def stop(self) -> None:
        self._signal(signal.SIGSTOP)

    def cont(self) -> None:
        self._signal(signal.SIGCONT)

    def finish(self, timeout_s: float = 15.0) -> None:
        """End it cleanly if it still runs (SIGTERM: it sends session-end and writes
        publish.json), killing it after ``timeout_s``; close its files."""
        if self.alive():
            self.killed = True  # (a SIGTERM before its handler is set ends it with -15)
            self.cont()
            self._signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.kill()
        self._reader.join(timeout=5.0)
        self._stdout.close()
        self._stderr.close()

    def stderr_text(self) -> str:
        path = self.folder / "publish.err"
        return path.read_text(encoding="utf-8", errors="replace") if path.exists() else ""

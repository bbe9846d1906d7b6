"""Playing one chaos run: the headless game as a process of its own (``python main.py
play --headless``), on the simulated patient with the schedule's faults (``--faults``), or
on live LSL streams from the device emulator (``chaos.emulator``) while the device events
happen to it. What the run leaves is a ``RunOutput``, what ``chaos.invariants`` judges.

Device events run in order: each starts at its time on the first emulator's clock or when
the one before it has finished, whichever is later (a foreign device's time counts from
when it publishes: an emulator takes seconds to start); the sensor faults go to the first
emulator only (a restarted device is a sound one). A run's folder holds the fault file,
the game's session folder (``game/``), its stdout/stderr, and one folder per emulator
process (``device-1/``, ``device-2/``, ``foreign-1/``, ...).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from chaos.emulator import ROOT, Emulator, child_env
from chaos.schedule import OPPOSITE, SUBJECTS, DeviceEventKind, RunPlan

STDERR_TAIL = 4000          # characters of a process's stderr kept in the output
SIM_TIMEOUT_S = 900.0       # wall s a simulated session may take before it counts as hung
LSL_MARGIN_S = 240.0        # wall s beyond its real-time length an lsl session may take
DEVICE_EXTRA_S = 90.0       # the emulator publishes this long beyond the planned session
START_TIMEOUT_S = 120.0     # wall s for the first emulator to start publishing


@dataclass
class RunOutput:
    """What one run left. returncode: the game's exit status (None: it did not end and was
    killed after ``timed_out``); stderr: its tail; error_log: the tail of the session
    folder's error.log, where the game keeps the traceback of an error that ended a session
    ("" without one); session: session.json's content (None:
    none, ``session_error`` says why); device_label: an lsl run's truth label, the same for
    every cycle (the device plays one behaviour all session), None for sim runs, whose
    cycles carry ``truth_label`` in session.json; emulator_errors: an emulator process's
    failure texts (a traceback, an exit it was not asked for); outages: the device
    events that happened, (what happened, the outage's planned length s); states: (t s,
    status) of every tracking state of tracking.csv (lsl runs);
    lasting_faults: the schedule's faults that break the device for good
    (``RunPlan.lasting_faults``), the only ones a session may end for; notes: what the run
    did (device events as they happened); wall_s: the run's wall time; cpu_s: the game
    process's CPU time (user and system)."""

    index: int
    kind: str
    planned_play_s: float
    returncode: int | None
    stderr: str
    timed_out: bool = False
    error_log: str = ""
    session: dict | None = None
    session_error: str | None = None
    device_label: str | None = None
    emulator_errors: list[str] = field(default_factory=list)
    outages: tuple[tuple[str, float], ...] = ()
    states: tuple[tuple[float, str], ...] = ()
    lasting_faults: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    cpu_s: float = 0.0
    folder: str = ""


def play_command(plan: RunPlan, folder: Path, session_id: str | None = None) -> list[str]:
    """The game's command line for ``plan`` in ``folder`` (``session_id``: an lsl run's)."""
    cmd = [sys.executable, str(ROOT / "main.py"), "play", "--headless", "--no-3d", "--quiet",
           "--exercise", plan.level, "--duration", f"{plan.play_s:g}", "--out", str(folder / "game"),
           "--data-dir", str(folder / "data")]
    if session_id is None:
        cmd += ["--subject", plan.subject, "--profile", plan.profile, "--seed", str(plan.patient_seed)]
        if plan.faults:
            cmd += ["--faults", str(folder / "faults.toml")]
    else:
        cmd += ["--source", "lsl", "--lsl-source-id", session_id, "--lsl-timeout", "60"]
    return cmd


def read_session_file(game_dir: Path) -> tuple[dict | None, str | None]:
    """(session.json's content, None) or (None, why there is none)."""
    path = game_dir / "session.json"
    if not path.exists():
        return None, f"no session.json in {game_dir}"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return None, f"{path}: unreadable ({exc})"
    return (data, None) if isinstance(data, dict) else (None, f"{path}: not a JSON object")


ERROR_LOG = "error.log"  # the session folder's record of an error that ended the session (game.app)


def _tail(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")[-STDERR_TAIL:] if path.exists() else ""


def _write_schedule(plan: RunPlan, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "faults.toml").write_text(plan.fault_file(), encoding="utf-8")


def run_sim(plan: RunPlan, folder: Path, timeout_s: float = SIM_TIMEOUT_S) -> RunOutput:
    """Play a sim run's session to its end (or ``timeout_s`` wall s)."""
    _write_schedule(plan, folder)
    t0 = time.monotonic()
    with open(folder / "play.out", "w") as out, open(folder / "play.err", "w") as err:
        proc = subprocess.Popen(play_command(plan, folder), cwd=ROOT, env=child_env(), stdout=out, stderr=err,
                                start_new_session=True)
        timed_out, cpu_s = wait_process(proc, timeout_s)
    session, why = read_session_file(folder / "game")
    return RunOutput(plan.index, plan.kind, plan.play_s, None if timed_out else proc.returncode,
                     _tail(folder / "play.err"), timed_out=timed_out, error_log=_tail(folder / "game" / ERROR_LOG),
                     session=session, session_error=why,
                     lasting_faults=plan.lasting_faults(),
                     wall_s=time.monotonic() - t0, cpu_s=cpu_s, folder=str(folder))



def exited(proc: subprocess.Popen) -> bool:
    """Whether ``proc`` has ended, without reaping it (``wait_process`` reaps it, for its
    CPU time)."""
    if proc.returncode is not None:
        return True
    try:
        return os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None
    except ChildProcessError:
        return True


def wait_process(proc: subprocess.Popen, timeout_s: float) -> tuple[bool, float]:
    """Wait for ``proc`` (killed after ``timeout_s`` wall s); (timed out, its CPU time s,
    user and system). Reaped with ``os.wait4`` for the CPU time; ``proc.returncode`` is set."""
    deadline = time.monotonic() + timeout_s
    timed_out = False
    while True:
        pid, status, usage = os.wait4(proc.pid, 0 if timed_out else os.WNOHANG)
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            return timed_out, usage.ru_utime + usage.ru_stime
        if time.monotonic() > deadline:
            proc.kill()
            timed_out = True
        else:
            time.sleep(0.05)


class _LiveRun:
    """The processes of one lsl run and the device events done to them."""

    def __init__(self, plan: RunPlan, folder: Path):
        self.plan, self.folder = plan, folder
        self.session = f"chaos{plan.seed}-{plan.index}-{uuid.uuid4().hex[:6]}"
        self.emulators: list[Emulator] = []
        self.notes: list[str] = []
        self.game: subprocess.Popen | None = None
        self.t0: float | None = None
        self.outages: list[tuple[str, float]] = []

    def device(self, faults: bool = False, wait_s: float = 0.0) -> Emulator:
        n = sum(e.folder.name.startswith("device") for e in self.emulators) + 1
        p = self.plan
        emu = Emulator(self.folder / f"device-{n}", self.session, p.subject, p.profile, p.patient_seed, p.level,
                       p.session_s + DEVICE_EXTRA_S, self.folder / "faults.toml" if faults and p.faults else None,
                       wait_s)
        self.emulators.append(emu)
        return emu

    def foreign(self) -> Emulator:
        """A foreign device: another session id (so another source id and desc/rehab session),
        another patient of the opposite behaviour, taking over when the device is gone."""
        n = sum(e.folder.name.startswith("foreign") for e in self.emulators) + 1
        p = self.plan
        other = SUBJECTS[(SUBJECTS.index(p.subject) + 1) % len(SUBJECTS)]
        emu = Emulator(self.folder / f"foreign-{n}", foreign_session(self.session), other, OPPOSITE[p.profile],
                       p.patient_seed + 1, p.level, p.session_s + DEVICE_EXTRA_S, None, 0.0)
        self.emulators.append(emu)
        return emu

    def now(self) -> float:
        """s of the first emulator's session time."""
        return time.monotonic() - self.t0

    def sleep(self, seconds: float) -> bool:
        """Sleep up to ``seconds`` s; False when the game ended meanwhile."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if exited(self.game):
                return False
            time.sleep(min(0.05, max(0.0, end - time.monotonic())))
        return not exited(self.game)

    def started(self, emu: Emulator) -> bool:
        """Wait until ``emu`` publishes (up to ``START_TIMEOUT_S``); False when the game
        ended meanwhile or ``emu`` did not start (noted)."""
        end = time.monotonic() + START_TIMEOUT_S
        while not emu.started.is_set():
            if exited(self.game):
                return False
            if time.monotonic() > end or not emu.alive():
                self.notes.append(f"{emu.folder.name} did not start within {START_TIMEOUT_S:g} s")
                return not exited(self.game)
            time.sleep(0.05)
        return True

    def events(self, device: Emulator) -> None:
        for ev in self.plan.device_events:
            if not self.sleep(ev.t - self.now()):
                self.notes.append(f"{ev.describe()}: not done, the game had ended")
                return
            t = self.now()
            if ev.kind is DeviceEventKind.STALL:
                device.stop()
                alive = self.sleep(ev.duration)
                device.cont()
            elif ev.kind is DeviceEventKind.RESTART:
                device.kill()
                alive = self.sleep(ev.duration)
                device = self.device() if alive else device
            else:
                device.kill()
                foreign = self.foreign()
                alive = self.started(foreign) and self.sleep(ev.duration)  # its time counts from its start
                foreign.kill()
                device = self.device() if alive else device
            what = f"{ev.kind} at {t:.1f} s for {ev.duration:.1f} s"
            self.notes.append(what)
            if not alive:
                what += f" (the game ended {self.now() - t:.1f} s into it)"
            self.outages.append((what, ev.duration))
            if not alive:
                return


def foreign_session(session: str) -> str:
    """The foreign device's session id: its stream names and source ids start with the
    device's session id (``--lsl-source-id`` is a prefix), so the game's filter lets them
    through and only the device's identity can tell them apart."""
    return f"{session}-foreign"


def run_lsl(plan: RunPlan, folder: Path, margin_s: float = LSL_MARGIN_S) -> RunOutput:
    """Play an lsl run: the game and the emulator in processes of their own, the device
    events done to the emulator as the session runs, every emulator ended afterwards."""
    _write_schedule(plan, folder)
    live = _LiveRun(plan, folder)
    start = time.monotonic()
    timed_out, cpu_s = False, 0.0
    with open(folder / "play.out", "w") as out, open(folder / "play.err", "w") as err:
        live.game = subprocess.Popen(play_command(plan, folder, live.session), cwd=ROOT, env=child_env(),
                                     stdout=out, stderr=err, start_new_session=True)
        try:
            device = live.device(faults=True, wait_s=60.0)
            if device.started.wait(START_TIMEOUT_S):
                live.t0 = device.t0
                live.events(device)
            else:
                live.notes.append(f"the emulator did not start within {START_TIMEOUT_S:g} s")
            budget = plan.session_s + sum(e.duration for e in plan.device_events) + margin_s
            timed_out, cpu_s = wait_process(live.game, max(1.0, budget - (time.monotonic() - start)))
        finally:
            if live.game.poll() is None:
                live.game.kill()
                live.game.wait()
            for emu in live.emulators:
                emu.finish()
    session, why = read_session_file(folder / "game")
    return RunOutput(plan.index, plan.kind, plan.play_s, None if timed_out else live.game.returncode,
                     _tail(folder / "play.err"), timed_out=timed_out, error_log=_tail(folder / "game" / ERROR_LOG),
                     session=session, session_error=why,
                     device_label=device_label(folder),
                     emulator_errors=[x for e in live.emulators for x in emulator_errors(e)],
                     outages=tuple(live.outages), states=tracking_states(folder / "game"), lasting_faults=plan.lasting_faults(), notes=live.notes,
                     wall_s=time.monotonic() - start, cpu_s=cpu_s, folder=str(folder))


def tracking_states(game_dir: Path) -> tuple[tuple[float, str], ...]:
    """(t s, status) of each row of the session's tracking.csv (none without a readable one)."""
    from game.session import CSV_NAME, read_tracking_csv

    try:
        cols = read_tracking_csv(game_dir / CSV_NAME)
    except (OSError, ValueError):
        return ()
    return tuple(zip(cols["t"].tolist(), cols["status"].tolist()))


def emulator_errors(emu: Emulator) -> list[str]:
    """What went wrong in an emulator process the run did not kill: a traceback, a
    non-zero exit."""
    text = emu.stderr_text()
    errors = []
    if "Traceback (most recent call last)" in text:
        errors.append(f"{emu.folder.name}: traceback: {text.strip().splitlines()[-1]}")
    if not emu.killed and emu.proc.returncode not in (0, None):
        errors.append(f"{emu.folder.name}: exit status {emu.proc.returncode}")
    return errors


def device_label(folder: Path) -> str | None:
    """The one truth label of every cycle the run's device played (its truth files,
    ``device-*/truth``), None when there is none or more than one."""
    from tracking.truth.cycles import read_cycles

    labels = set()
    for path in sorted(folder.glob("device-*/truth/cycles.csv")):
        labels |= {c.label for c in read_cycles(path)}
    return labels.pop() if len(labels) == 1 else None


def run(plan: RunPlan, folder: Path) -> RunOutput:
    """Play ``plan`` in ``folder`` (a new or empty folder)."""
    return run_lsl(plan, folder) if plan.kind == "lsl" else run_sim(plan, folder)


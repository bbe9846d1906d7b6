"""Playing an lsl chaos run: the headless game on live LSL streams over loopback
(``--source lsl``) from the device emulator (``chaos.emulator``), both processes of their
own, while the device events happen to the emulator.

Device events run in order: each starts at its time on the first emulator's clock or when
the one before it has finished, whichever is later (a foreign device's time counts from
when it publishes: an emulator takes seconds to start); the sensor faults go to the first
emulator only (a restarted device is a sound one). Beside the game's files, the run's
folder holds one folder per emulator process (``device-1/``, ``device-2/``,
``foreign-1/``, ...: truth, publish.json, output).
"""
from __future__ import annotations

import subprocess
import time
import uuid
from pathlib import Path

from chaos.emulator import Emulator
from chaos.execute import play_command, write_schedule
from chaos.output import ERROR_LOG, RunOutput, read_session_file, tracking_states
from chaos.processes import ROOT, child_env, exited, tail, wait_process
from chaos.schedule import OPPOSITE, SUBJECTS, DeviceEventKind, RunPlan

LSL_MARGIN_S = 240.0        # wall s beyond its real-time length an lsl session may take
DEVICE_EXTRA_S = 90.0       # the emulator publishes this long beyond the planned session
START_TIMEOUT_S = 120.0     # wall s for an emulator to start publishing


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
        """A foreign device under the device's stream names (``foreign_identity``), another
        patient of the opposite behaviour, taking over when the device is gone."""
        n = sum(e.folder.name.startswith("foreign") for e in self.emulators) + 1
        p = self.plan
        other = SUBJECTS[(SUBJECTS.index(p.subject) + 1) % len(SUBJECTS)]
        emu = Emulator(self.folder / f"foreign-{n}", self.session, other, OPPOSITE[p.profile], p.patient_seed + 1,
                       p.level, p.session_s + DEVICE_EXTRA_S, None, 0.0, foreign_identity(self.session, p.index + n))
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


def foreign_identity(session: str, n: int) -> tuple[str, ...]:
    """The publish options of a foreign device (``n``: the run's index plus the foreign
    device's number, so that runs alternate): the stream names are the device's; for odd
    ``n`` it announces another ``rehab/session`` under the device's source ids too, for even
    ``n`` another source id that still starts with the device's session id (the game's
    ``--lsl-source-id`` is a prefix and lets it through). Only the pinned identity tells
    either from the device."""
    other = f"{session}-foreign{n}"
    return ("--device-session", other) if n % 2 else ("--source-id", other)


def run_lsl(plan: RunPlan, folder: Path, margin_s: float = LSL_MARGIN_S) -> RunOutput:
    """Play an lsl run: the game and the emulator in processes of their own, the device
    events done to the emulator as the session runs, every emulator ended afterwards."""
    write_schedule(plan, folder)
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
                     tail(folder / "play.err"), timed_out=timed_out, error_log=tail(folder / "game" / ERROR_LOG),
                     session=session, session_error=why,
                     device_label=device_label(folder),
                     emulator_errors=[x for e in live.emulators for x in emulator_errors(e)],
                     outages=tuple(live.outages), states=tracking_states(folder / "game"),
                     lasting_faults=plan.lasting_faults(), notes=live.notes,
                     wall_s=time.monotonic() - start, cpu_s=cpu_s, folder=str(folder))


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

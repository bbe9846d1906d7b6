"""What a chaos run leaves (``RunOutput``), read from its session folder: what the
invariants (``chaos.invariants``) judge, as plain data."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class RunOutput:
    """What one run left. returncode: the game's exit status (None: it did not end and was
    killed after ``timed_out``); stderr: its tail; error_log: the tail of the session
    folder's error.log, where the game keeps the traceback of an error that ended a session
    ("" without one); session: session.json's content (None: none, ``session_error``
    says why); device_label: an lsl run's truth label, the same for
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


def tracking_states(game_dir: Path) -> tuple[tuple[float, str], ...]:
    """(t s, status) of each row of the session's tracking.csv (none without a readable one)."""
    from game.session import CSV_NAME, read_tracking_csv

    try:
        cols = read_tracking_csv(game_dir / CSV_NAME)
    except (OSError, ValueError):
        return ()
    return tuple(zip(cols["t"].tolist(), cols["status"].tolist()))

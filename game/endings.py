"""How a session ends for a fault: the reason it records, and the exit status.

A session that cannot go on (calibration not completed or implausible, an error in a
session step, the disk full, a device outage too long) is kept as cut short
(``GameApp.end_for_fault`` / ``GameApp.fail``): session.json ``complete: false`` with the
``reason``. The command line then prints ``fault_line`` and exits with
``session_exit_status``: the one rule from a session's summary to the exit status.
"""
from __future__ import annotations

import errno

EXIT_SESSION_FAULT = 4  # the session ended for a fault (complete: false, session.json says why)


def session_exit_status(data: dict | None) -> int:
    """The exit status of a session that ran, from its summary (``GameApp.last_session``):
    0 when it ended as meant (``complete``) and its files were written, else
    ``EXIT_SESSION_FAULT``. The one rule for every fault end (calibration not completed, a
    tracker or device error, the disk full, a device outage too long)."""
    ok = data is not None and data.get("complete") and not data.get("not_written")
    return 0 if ok else EXIT_SESSION_FAULT


def fault_line(data: dict | None, folder) -> str:
    """The one line that says why a session ended for a fault, where it is kept, and what
    could not be written (the verdicts counted here, so a full disk does not lose them)."""
    reason = (data or {}).get("reason") or "unknown"
    c = (data or {}).get("counts") or {}
    record_errors = (data or {}).get("not_written") or []
    line = f"error: session cut short: {reason}" if not (data or {}).get("complete") else "error: session ended"
    if record_errors:
        line += (f"; NOT written: {'; '.join(record_errors)}; judged {c.get('cycles', 0)} cycles "
                 f"({c.get('proper', 0)} proper, {c.get('compensatory', 0)} compensatory, "
                 f"{c.get('unjudged', 0)} not judged)")
    return line + f" (session folder {folder})"


def fault_reason(exc: BaseException, phase: str | None = None) -> str:
    """The one-line cause of a session that an error ended (session.json's ``reason``):
    a full disk by name, else the error's type and message, with the phase it came in."""
    if isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
        return f"disk full: {exc}"
    where = f" during {phase}" if phase else ""
    return f"error{where}: {type(exc).__name__}: {exc}"

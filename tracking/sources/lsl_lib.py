"""liblsl through pylsl: imported lazily (liblsl starts threads on import) and configured
once, and the clock offset between a stream's host and this one. Shared by the outlets
(``lsl_publish``) and the inlets (``lsl_inlets``, ``lsl``)."""
from __future__ import annotations

import socket

LSL_LOG_LEVEL = -3  # liblsl's log verbosity: -3 fatal only (its INFO/ERR lines are noise for users)
_configured = False


def load_pylsl():
    """pylsl, imported lazily and configured once."""
    global _configured
    import pylsl

    if not _configured:
        _configured = True
        try:
            pylsl.set_config_content(f"[log]\nlevel = {LSL_LOG_LEVEL}\n")
        except Exception:  # liblsl already initialised by someone else: keep its settings
            pass
    return pylsl


def clock_offset(inlet, full, timeout: float) -> float:
    """s to add to the stream's time stamps to put them on this machine's clock: LSL's
    time correction, or exactly 0 for a stream of this very host (same clock; LSL's
    estimate would only add its own +-0.1 ms noise)."""
    if full.hostname() == socket.gethostname():
        return 0.0
    return inlet.time_correction(timeout=timeout)



def lost_error(pylsl) -> type:
    """The exception a pylsl inlet without recovery raises once its outlet is gone (kept
    in ``pylsl.util`` by pylsl 1.16 and later)."""
    from pylsl.util import LostError

    return LostError

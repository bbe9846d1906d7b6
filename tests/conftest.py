"""Test configuration: everything headless (no screen, no GUI physics server)."""
import contextlib
import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

SHARED = ROOT.parent / "shared"


@contextlib.contextmanager
def without_report():
    """Sessions played inside this block do not build their report (matplotlib figures and
    a PDF: seconds of CPU a session). Only for tests that never look at the report; the
    report has tests of its own (test_report.py, test_game_headless's compensatory session)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("game.report.build_report", lambda folder: [])
        yield


@pytest.fixture()
def no_report():
    """The test's sessions build no report (see without_report)."""
    with without_report():
        yield

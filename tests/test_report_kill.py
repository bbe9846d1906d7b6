"""A kill while the report is written leaves no temporary image (issue 11, case 10): the
figures are rendered in memory and written in one step; what an older killed build left
is removed by the next build."""
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from game.report import build_report
from game.runner import SessionRunner
from game.settings import PatientSettings
from test_game_fakes import scripted

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def session(tmp_path):
    source, tracker, level, _ = scripted(displacements=(0.03, 0.15))
    r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path / "s", tracker=tracker, hold_s=0.5)
    t = 0.0
    while not r.finished:
        t += 0.1
        r.advance_to(t)
    r.close()
    return tmp_path / "s"


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_temporaries_of_a_killed_build_are_removed_by_the_next(session):
    out = session / "report"
    out.mkdir()
    (out / ".summary.png.0a1b2c3d.png").write_bytes(b"\x89PNG half")  # what SIGKILL left
    (out / "notes.txt").write_text("the therapist's")  # not ours: kept
    build_report(session)
    assert temporaries(out) == [] and (out / "notes.txt").exists()
    assert (out / "summary.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_sigkill_while_a_figure_is_rendered_leaves_no_temporary_file(session):
    """The build kills itself in the middle of rendering the third figure."""
    script = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {str(ROOT)!r})
        import matplotlib.figure
        from game.report import build_report
        calls = []
        plain = matplotlib.figure.Figure.savefig
        def savefig(self, fname, *a, **k):
            calls.append(fname)
            if len(calls) == 3:
                os.kill(os.getpid(), signal.SIGKILL)
            return plain(self, fname, *a, **k)
        matplotlib.figure.Figure.savefig = savefig
        build_report({str(session)!r})
    """)
    p = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, timeout=120)
    assert p.returncode == -signal.SIGKILL, p.stderr.decode()
    out = session / "report"
    assert temporaries(out) == []
    assert {"shoulder_top_view.png", "displacement.png"} <= set(os.listdir(out))

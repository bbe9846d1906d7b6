"""The session report, rebuilt from the files (python main.py report DIR)."""
import pytest

import main
from game.runner import SessionRunner
from game.settings import PatientSettings
from test_game_fakes import scripted


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("session")
    source, tracker, level, _ = scripted(displacements=(0.03, 0.15, 0.03))
    r = SessionRunner(source, PatientSettings(name="Eve"), level, out_dir=out, tracker=tracker, hold_s=0.5)
    t = 0.0
    while not r.finished:
        t += 0.02
        r.advance_to(t)
    r.close()
    return out


@pytest.mark.slow
def test_report_command_writes_the_figures(session_dir, capsys):
    assert main.main(["report", str(session_dir)]) == 0
    for name in ("shoulder_top_view.png", "displacement.png", "scores.png", "summary.png"):
        p = session_dir / "report" / name
        assert p.exists() and p.stat().st_size > 10_000
    assert (session_dir / "report" / "report.pdf").read_bytes().startswith(b"%PDF")
    import matplotlib.image as mpimg

    page = mpimg.imread(session_dir / "report" / "summary.png")
    assert page.shape[0] > page.shape[1]  # one portrait page
    # the compensatory cycle is shaded orange in the displacement plot
    img = mpimg.imread(session_dir / "report" / "displacement.png")[..., :3]
    orange = (img[..., 0] > 0.9) & (img[..., 1] > 0.75) & (img[..., 1] < 0.95) & (img[..., 2] < 0.85)
    assert orange.sum() > 500


def test_report_of_a_folder_without_session_fails_clearly(tmp_path, capsys):
    assert main.main(["report", str(tmp_path)]) == 2
    assert "session.json" in capsys.readouterr().err


def test_summary_lines_name_counts(session_dir):
    from game.report import summary_lines
    from game.session import read_session

    lines = summary_lines(read_session(session_dir))
    assert "cycles 3" in lines[1] and "compensatory 1" in lines[1]
    assert "Eve" in lines[0]

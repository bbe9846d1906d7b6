"""Progress bars of long runs go to stderr, leave the samples unchanged, and --quiet hides them."""
import numpy as np
import pytest

from tracking.hal import ListSource, RobotSample, SourceInfo
from tracking.sources.progress import ProgressSource


def source(n=300, rate=25.0):
    info = SourceInfo("end-effector", "right", {"robot": rate}, name="fake")
    p = np.zeros(3)
    return ListSource(info, [RobotSample(10.0 + k / rate, p, p, p) for k in range(n)])


@pytest.mark.parametrize("quiet", [False, True])
def test_progress_source_passes_every_sample_and_shows_the_time(capsys, quiet):
    src = source()
    shown = ProgressSource(src, 12.0, "simulate", quiet=quiet)
    assert shown.info is src.info
    assert [s.t for s in shown] == [s.t for s in src]
    err = capsys.readouterr().err
    if quiet:
        assert err == ""
    else:
        assert "simulate" in err and "/12" in err  # seconds done of the session's 12


def test_simulate_shows_a_bar_and_quiet_does_not(tmp_path, capsys):
    import main

    assert main.main(["simulate", "--profile", "proper", "--duration", "3", "--out", str(tmp_path / "a")]) == 0
    captured = capsys.readouterr()
    assert "simulate" in captured.err and "/3" in captured.err and captured.out.startswith("simulated 3.0 s")
    assert main.main(["simulate", "--profile", "proper", "--duration", "3", "--out", str(tmp_path / "b"),
                      "--quiet"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_evaluate_inertial_shows_subjects_done(tmp_path, capsys):
    import main

    argv = ["evaluate", "inertial", "--out", str(tmp_path), "--subjects", "S1", "--duration", "20",
            "--no-sensitivity", "--jobs", "1"]
    assert main.main(argv) == 0
    captured = capsys.readouterr()
    assert "evaluate inertial" in captured.err and "1/1" in captured.err
    assert captured.out.startswith("evaluate inertial:\n") and "conventional" in captured.out
    assert main.main(argv + ["--quiet"]) == 0
    assert "1/1" not in capsys.readouterr().err

"""What patient and therapist see: no invisible interactive window, the indicator's
readout agreeing with its warning, the start label clear of the hand, screenshot names,
and the report of a session that never calibrated."""
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygame
import pytest

from game import hud
from game.feedback import ShoulderFeedback
from game.interactive import NO_DISPLAY, display_problem, invisible_notice

ROOT = Path(__file__).resolve().parents[1]


# -- 1. no display -----------------------------------------------------------------------
def test_display_problem_from_the_environment_and_the_chosen_driver():
    assert NO_DISPLAY in display_problem({}, None) if sys.platform.startswith("linux") else True
    assert display_problem({"DISPLAY": ":0"}, None) is None
    assert display_problem({"WAYLAND_DISPLAY": "wayland-0"}, "wayland") is None
    assert display_problem({"SDL_VIDEODRIVER": "dummy"}, "dummy") is None  # asked for: tests, CI
    # SDL fell back to an invisible driver although a display variable is set
    msg = display_problem({"DISPLAY": ":9"}, "offscreen")
    assert msg is not None and NO_DISPLAY in msg and "offscreen" in msg


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="DISPLAY is the X11/Wayland convention")
@pytest.mark.slow
def test_interactive_play_without_display_exits_2():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    p = subprocess.run([sys.executable, "main.py", "play"], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2, p.stderr
    assert "no display: use --headless" in p.stderr


# -- 3. readout and warning agree --------------------------------------------------------
def test_readout_keeps_counting_across_a_new_reach_while_outside():
    """The shoulder stays outside across a reach boundary: the 'outside for' number keeps
    growing (no reset to 0.0 s), and the warning is on exactly when it exceeds the limit."""
    fb = ShoulderFeedback(tolerance=0.10, allowed_s=1.0)
    out = np.array([0.0, 0.15, 0.0])
    seen = []
    for k, t in enumerate(np.arange(0.0, 3.0, 0.04)):
        if k == 40:  # t = 1.6 s: the judge ends the reach, a new one begins
            fb.new_cycle()
        fb.update(float(t), out)
        seen.append((fb.continuous_outside_s, fb.warning))
        assert fb.warning == (fb.continuous_outside_s > fb.allowed_s)
    assert seen[40][0] == pytest.approx(1.6) and seen[40][1]
    assert seen[-1][0] == pytest.approx(2.96)
    fb.update(3.0, np.zeros(3))  # back inside: both reset together
    assert fb.continuous_outside_s == 0.0 and not fb.warning


# -- 6. the start label ---------------------------------------------------------------------
@pytest.mark.parametrize("outer", [1, -1])
def test_start_label_is_on_the_outer_side_clear_of_the_hand(outer):
    pygame.font.init()
    # a rectangle seen on screen, start at a corner on the arm's outer side
    corners = np.array([[100, 100], [500, 100], [500, 400], [100, 400], [100, 100]], float)
    start = corners[2] if outer > 0 else corners[3]
    pos, anchor = hud.start_label_anchor(start, corners, outer)
    img = hud._rendered("start", 30, hud.TEXT, False)
    r = img.get_rect(**{anchor: pos})
    assert (r.centerx - start[0]) * outer > 0 and r.centery > start[1]  # outer side, outside the path
    hand = pygame.Rect(0, 0, 2 * 13, 2 * 13)
    hand.center = (int(start[0]), int(start[1]))
    assert not r.colliderect(hand)
    # reaching: the start is the centre, the label goes to the arm's outer side
    star = np.array([[300 + 150 * np.cos(a), 250 + 150 * np.sin(a)] for a in np.linspace(0, 2 * np.pi, 9)])
    pos, anchor = hud.start_label_anchor(np.array([300.0, 250.0]), star, outer)
    r = img.get_rect(**{anchor: pos})
    assert (r.centerx - 300) * outer > 0 and not r.colliderect(hand.move(300 - hand.centerx, 250 - hand.centery))


# -- 5. screenshot names --------------------------------------------------------------------
@pytest.mark.slow
def test_screenshot_names_carry_the_cycle_and_the_session_time(tmp_path, no_report):
    import json

    import main

    out = tmp_path / "s"
    assert main.main(["play", "--headless", "--profile", "compensatory", "--duration", "14", "--no-3d",
                      "--screenshot-every", "5", "--out", str(out)]) == 0
    data = json.loads((out / "session.json").read_text())
    shots = data["screens"]
    assert shots and all((out / s["file"]).exists() for s in shots)
    pat = re.compile(r"screens/(interval|warning|manual)_cycle(\d+)_t(\d+\.\d)s\.png$")
    for s in shots:
        m = pat.match(s["file"])
        assert m, s["file"]
        assert int(m.group(2)) == s["cycle"] and float(m.group(3)) == pytest.approx(s["t"], abs=0.051)
    cycles = {c["index"]: c for c in data["cycles"]}
    for s in shots:
        if s["reason"] == "warning" and s["cycle"] in cycles:  # shot in the cycle in progress (same clock)
            assert not s["cycle_judged"]
            assert cycles[s["cycle"]]["t_start"] <= s["t"] < cycles[s["cycle"]]["t_end"] + 1e-6
    first = shots[0]
    assert first["reason"] == "interval" and first["t"] > 1.0  # real time: after calibration, not 0.0
    assert first["t"] - first["t_play"] == pytest.approx(shots[-1]["t"] - shots[-1]["t_play"], abs=0.05)


# -- 4. report of a session that never calibrated -------------------------------------------
def test_report_of_a_session_that_never_calibrated_says_why(tmp_path):
    from game import report, session
    from game.runner import SessionRunner
    from game.settings import PatientSettings
    from test_game_fakes import scripted

    source, tracker, level, _ = scripted()
    tracker.converge_s = 1e9  # tracking never converges
    r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=1.0)
    r.advance_to(1e6)
    data = r.close()
    assert data["cycles"] == [] and data["calibration_s"] is None
    assert data["calibration"]["step"] == "move" and data["calibration"]["last_status"] == "converging"
    report.build_report(tmp_path)
    cols = report.read_tracking_csv(tmp_path / "tracking.csv")
    why = session.no_cycles_reason(data, cols)
    assert why.startswith("No cycles: calibration not completed") and "never reported OK" in why
    assert "converging" in why
    assert data["reason"] == session.no_cycles_reason(data)  # session.json says why, too
    assert (tmp_path / "report" / "summary.png").exists()
    fig = report.summary_page(data, cols)
    texts = " ".join(t.get_text() for t in fig.texts)
    assert "calibration not completed" in texts.replace("\n", " ") and not fig.axes  # no empty panels


def test_displacement_legend_names_every_truth_colour_and_sits_outside():
    import matplotlib.pyplot as plt

    from game import report

    cycles = [{"index": i + 1, "t_start": 5.0 * i, "t_end": 5.0 * (i + 1), "verdict": v, "truth_label": lab}
              for i, (v, lab) in enumerate([("proper", "proper"), ("proper", "transition"),
                                            ("compensatory", "compensatory")])]
    data = {"settings": {"tolerance_m": 0.1}, "cycles": cycles}
    t = np.arange(0.0, 15.0, 0.04)
    cols = {"t": t, "displacement": 0.05 + 0.1 * (t > 10)}
    fig, ax = plt.subplots()
    report.plot_displacement(ax, data, cols)
    leg = ax.get_legend()
    labels = [x.get_text() for x in leg.get_texts()]
    assert any("transition" in x for x in labels) and any("truth: proper" in x for x in labels)
    fig.canvas.draw()
    assert leg.get_window_extent().x0 >= ax.get_window_extent().x1  # beside the plot, not over the data
    plt.close(fig)


def test_a_left_armed_subject_file_plays_left_without_a_patient(tmp_path):
    """A guest's default settings (right) must not turn a left-armed virtual patient right."""
    import json

    import main

    subj = tmp_path / "left.toml"
    subj.write_text('base = "S2"\narm_side = "left"\n')
    out = tmp_path / "s"
    assert main.main(["play", "--headless", "--subject-file", str(subj), "--duration", "3", "--no-3d",
                      "--out", str(out)]) == 0
    data = json.loads((out / "session.json").read_text())
    assert data["source"]["info"]["arm_side"] == "left" and data["settings"]["arm_side"] == "left"


def test_start_label_at_the_bottom_of_a_circle_moves_off_the_legend():
    pygame.font.init()
    rect = pygame.Rect(0, 200, 720, 490)
    legend = hud.legend_rect(rect)
    start = np.array([365.0, 628.0])  # bottom of a circle, just above the legend row
    ring = np.column_stack([365 + 180 * np.cos(np.linspace(0, 2 * np.pi, 64)),
                            448 + 180 * np.sin(np.linspace(0, 2 * np.pi, 64))])
    size = hud._rendered("start", 30, hud.TEXT, False).get_size()
    pos, anchor = hud.start_label_anchor(start, ring, 1, avoid=legend, label_size=size)
    r = pygame.Rect((0, 0), size)
    setattr(r, anchor, pos)
    assert not r.colliderect(legend) and r.centerx > start[0]


def test_interactive_play_under_an_invisible_driver_says_so():
    assert "--headless" in invisible_notice({"SDL_VIDEODRIVER": "dummy"})
    assert "without a visible window" in invisible_notice({"SDL_VIDEODRIVER": "offscreen"})
    assert invisible_notice({"SDL_VIDEODRIVER": "x11", "DISPLAY": ":0"}) is None
    assert invisible_notice({"DISPLAY": ":0"}) is None


@pytest.mark.parametrize("lang, large", [("en", False), ("de", False), ("de", True)])
def test_the_live_patients_key_hint_stays_inside_the_path_panel(lang, large):
    """Seen under Xvfb in German large text: "Umschalt halten: lehnen" ran past the path
    panel into the readout. The hint follows the legend and shrinks to the panel."""
    from game import i18n

    pygame.font.init()
    surface = pygame.Surface((1280, 720))
    rect = hud.layout((1280, 720)).path
    i18n.set_language(lang)
    hud.set_style(large)
    try:
        last = hud.draw_legend(surface, rect, i18n._("mouse: hand   hold Shift: lean"))
    finally:
        hud.set_style(False)
        i18n.set_language("en")
    assert rect.left < last.left and last.right <= rect.right - 20


@pytest.mark.parametrize("window", [(800, 700), (1500, 600), (1280, 720), (2560, 1440), (1919, 1080)])
def test_a_window_of_any_size_shows_the_whole_picture_and_maps_the_mouse_back(window):
    """SDL's own scaling (pygame.SCALED) scales by whole factors: under Xvfb a window
    resized to 800x700 showed the 1280x720 picture cropped. The letterbox keeps the whole
    picture and its aspect inside the window; a window position maps back to the pixel drawn there."""
    from game.window import letterbox, to_canvas

    canvas = (1280, 720)
    box = letterbox(window, canvas)
    assert pygame.Rect((0, 0), window).contains(box)
    assert abs(box.width / box.height - 16 / 9) < 0.01
    assert box.width == window[0] or box.height == window[1]  # as large as the window allows
    for u, v in ((0, 0), (640, 360), (1279, 719), (100, 600)):  # canvas pixel -> window -> back
        wx = box.left + (u + 0.5) * box.width / canvas[0]
        wy = box.top + (v + 0.5) * box.height / canvas[1]
        assert to_canvas((int(wx), int(wy)), window, canvas) in {(u + du, v + dv) for du in (-1, 0) for dv in (-1, 0)}


def test_the_scaled_window_presents_the_canvas_scaled_into_a_smaller_window():
    """What the window shows after a resize: the canvas's corners at the letterbox's corners."""
    from game.window import ScaledWindow, letterbox

    pygame.display.init()
    win = ScaledWindow((1280, 720), 0)
    win.canvas.fill((0, 0, 255))
    pygame.draw.rect(win.canvas, (255, 255, 0), (0, 0, 1280, 720), 40)
    win.window = pygame.display.set_mode((800, 700))  # what a VIDEORESIZE hands over
    win.present()
    box = letterbox((800, 700), (1280, 720))
    shown = win.window

    def colour(xy):  # smoothscale blends neighbours a little
        return tuple(round(c / 32) * 32 for c in shown.get_at(xy)[:3])

    assert colour((box.left + 3, box.top + 3)) == (256, 256, 0)  # the canvas's corner, not cropped
    assert colour((box.right - 4, box.bottom - 4)) == (256, 256, 0)
    assert colour(box.center) == (0, 0, 256)
    assert colour((400, max(box.top - 5, 0))) == (0, 0, 0)  # the bar above
    pygame.display.quit()

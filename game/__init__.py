"""The training game: exercises, biofeedback, therapist settings, session reports, headless mode.

loop (fixed-timestep loop, injected ms clock), app (window, scenes, session life cycle),
runner (source -> tracker -> calibration -> exercise, no drawing), calibration, exercise
(path following, cycles, scores), scoring, feedback (the indicator's warning rule), hud
(drawing), view3d + avatar (PyBullet scene), settings (patients' TOML profiles),
difficulty, session + report (files and figures), sources (the session's sensor source;
the mouse-driven virtual patient comes from the sources registry), scenes/ (start, settings, calibration, play, pause, results),
cli_play / cli_report (subcommands). See docs/game.md.
"""

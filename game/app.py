"""The game application: window, scenes, the fixed-step loop, and the session life cycle.

``GameApp`` owns the pygame surface, the patient's settings (``game.settings``), the
current scene and, while a session runs, its ``SessionRunner``. One ``frame()``
handles the pending pygame events, advances the game in fixed steps and draws.
Interactive play starts in the start scene; headless play (``game.headless.run_headless``) goes
straight to calibration and play and advances the game time as fast as possible,
drawing only when a screenshot is due.
"""
from __future__ import annotations

import os
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path
import pygame

from game import hud
from game.audio import AudioFeedback, SilentPlayer, open_player
from game.i18n import _, language, set_language
from game.loop import Clock, FixedStepLoop, ManualClock, MonotonicClock
from game.player_input import PlayerInput, PygameInput
from game.window import ScaledWindow
from game.endings import fault_reason
from game.session import CSV_NAME, JSON_NAME, writable_folder
from game.settings import PatientSettings, SettingsError, SettingsStore, default_data_dir, with_value
from tracking.io.memory import release_free_memory

STEP_MS = 10


@dataclass
class PlayConfig:
    """What to play. source: ["sim"] | ["replay", PATH] | ["lsl"]; duration: s of play
    (None = the level's); out: session folder (None = a new folder in the data dir)."""

    exercise: str = "rectangle"
    subject: str = "S1"
    subject_file: str | None = None
    profile: str = "paper"
    seed: int = 0
    arm: str | None = None
    sensor_file: str | None = None
    source: list[str] = field(default_factory=lambda: ["sim"])
    duration: float | None = None
    out: str | None = None
    data_dir: str | None = None
    patient: str | None = None
    headless: bool = False
    scripted: bool = False  # interactive with --source sim: the scripted patient instead of the mouse
    view3d: bool = True
    screenshot_every_s: float = 10.0
    size: tuple[int, int] = hud.SIZE
    lang: str | None = None  # the language (game.i18n); None = the patient's setting
    large_text: bool = False  # large-text / high-contrast mode, besides the patient's setting
    fullscreen: bool = False
    hand_smoothing_s: float | None = None  # s, the live patient's hand lag (None: tracking.sim.hand_follower.LAG_S)
    extra: dict = field(default_factory=dict)  # further source options (lsl names, faults)
    overwrite: bool = False  # out may hold an earlier session, replaced
    overrides: dict = field(default_factory=dict)  # settings field -> value for this session only (--tolerance-cm)
    quiet: bool = False  # headless: no progress bar


class GameApp:
    def __init__(self, config: PlayConfig, clock: Clock | None = None, surface: pygame.Surface | None = None,
                 player_input: PlayerInput | None = None):
        self.config = config
        if config.headless:
            os.environ["SDL_VIDEODRIVER"] = "dummy"
            os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
        pygame.display.init()
        pygame.font.init()
        self.window: ScaledWindow | None = None  # a visible window of any size, the scenes' canvas scaled into it
        if surface is None:
            flags = window_flags(config)
            if flags:
                self.window = ScaledWindow(config.size, flags)
                surface = self.window.canvas
            else:
                surface = pygame.display.set_mode(config.size)
            pygame.display.set_caption(_("Rehabilitation training game"))
        self.screen = surface
        # pointer (in canvas pixels) and lean key, read each step
        self.input = player_input or PygameInput(None if self.window is None else self.window.to_canvas)
        self.clock = clock or (ManualClock() if config.headless else MonotonicClock())
        self.loop = FixedStepLoop(self.clock, STEP_MS)
        self.store = SettingsStore(Path(config.data_dir) if config.data_dir else default_data_dir())
        self.settings = PatientSettings()
        self.settings_error: str | None = None
        self.exercise_name = config.exercise
        if config.patient:
            self.settings = self.store.load(config.patient)  # a bad file raises SettingsError (file, field)
            if not config.headless:
                self.follow_plan()
        self.apply_patient_style()
        self.runner = None
        self.live_patient = None  # the live virtual patient the player steers (game.sources.SteeredPatient), if any
        self.game_events = None  # live play: the LSL rehab-game-events outlet (game.events)
        self.audio = None  # the running session's game.audio.AudioFeedback
        self._audio_player = None  # opened with the first session
        self.last_session: dict | None = None
        self.last_session_dir: Path | None = None
        self.fault: str | None = None  # why the last session ended for a fault (end_for_fault), else None
        self.record_errors: list[str] = []  # the last session's files that could not be written
        self.running = True
        self.view3d = None
        self.scene = None
        self._view3d_failed = None

    def apply_patient_style(self) -> None:
        """Language and text size of the current patient (``--lang`` / ``--large-text`` win)."""
        lang = self.config.lang or self.settings.language
        if lang != language():
            set_language(lang)
        hud.set_style(self.config.large_text or self.settings.large_text)

    # -- scenes ---------------------------------------------------------------------------
    def set_scene(self, scene) -> None:
        if self.game_events is not None:
            t = None if self.runner is None or self.runner.state is None else self.runner.state.t
            if scene.name == "pause":
                self.game_events.publish("pause", t)
            elif self.scene is not None and self.scene.name == "pause":
                self.game_events.publish("resume", t)
            self.game_events.publish("scene", t, name=scene.name)
        self.apply_patient_style()  # the patient (and so the language) may have changed
        self.scene = scene
        self._dirty = True  # a new scene is drawn at the next frame
        self.loop.reset_timing()

    def frame(self) -> int:
        """Handle events, run the due fixed steps, draw and flip. Returns the steps run.
        A still scene (not ``animated``) is drawn only after an event or a scene change:
        an idle start screen or pause costs next to no CPU."""
        events = pygame.event.get()
        if self.window is not None:
            events = [self.window.event(e) for e in events]  # mouse positions in canvas pixels
        for event in events:
            if event.type == pygame.QUIT:
                self.quit()
                continue
            self.scene.handle(event)
        if not self.running:  # closed in this frame: no scene steps on (a busy scene would open play
            return 0          # on the session just kept and closed)
        drawn = False

        def draw() -> None:
            nonlocal drawn
            if events or self.scene.animated or self._dirty:
                self.scene.draw(self.screen)
                self._dirty, drawn = False, True

        steps = self.loop.frame(self.scene.update, draw)
        if drawn:
            if self.window is not None:
                self.window.present()
            else:
                pygame.display.flip()
        return steps

    def quit(self) -> None:
        """The window closed (or Quit): a session in play ends as with Esc, one still
        calibrating is kept as cut short."""
        if self.runner is not None:
            self.finish_session(None if self.runner.exercise is not None else "window closed during calibration")
        self.running = False

    def abandon(self, reason: str) -> None:
        """The game cannot go on (the display lost, an error): keep the running session as
        cut short (``reason``: how) and stop."""
        if self.runner is not None:
            self.finish_session(reason)
        self.running = False

    def end_for_fault(self, reason: str) -> None:
        """The session cannot go on (calibration failed, a tracker or device error, the disk
        full): keep it as cut short with ``reason`` (session.json ``complete: false``, the
        report's "no cycles" page when there are none, the history) and remember why."""
        self.fault = reason
        if self.runner is not None:
            self.finish_session(reason)

    def fail(self, exc: BaseException) -> None:
        """An error escaped the session's step (``fault_reason`` names it): the session ends
        for that fault, its traceback goes to ``error.log`` in the session folder."""
        folder = self.runner.out_dir if self.runner is not None else None
        reason = fault_reason(exc, None if self.runner is None else self.runner.phase)
        if folder is not None:
            try:
                (folder / "error.log").write_text("".join(traceback.format_exception(exc)), encoding="utf-8")
            except OSError:  # the disk may be full: the reason still goes to session.json if it can
                pass
        self.end_for_fault(reason)

    def close(self) -> None:
        """Release the 3-D view (and its render process) and the game-events outlet."""
        if self.game_events is not None:
            self.game_events.close()
            self.game_events = None
        if self.view3d is not None:
            self.view3d.close()
            self.view3d = None

    # -- 3-D view ---------------------------------------------------------------------------
    def get_view3d(self):
        """The 3-D view, built on first use (None when switched off or unavailable)."""
        if not self.config.view3d or self._view3d_failed:
            return None
        if self.view3d is None:
            try:
                from game.view3d import View3D

                self.view3d = View3D(hud.layout(self.config.size).view3d.size,
                                     mode="inline" if self.config.headless else "process")
            except Exception as exc:  # no body model yet / pybullet problem: play without it
                self._view3d_failed = f"3-D view off: {exc}"
                return None
        return self.view3d

    def follow_plan(self, after: str | None = None) -> None:
        """Choose the exercise from the patient's plan: its first level, or the one after
        ``after`` (cyclically). Unknown names in the plan are skipped."""
        from tracking.level import list_levels

        plan = [n for n in self.settings.exercise_plan if n in list_levels()]
        if not plan:
            return
        if after in plan:
            self.exercise_name = plan[(plan.index(after) + 1) % len(plan)]
        else:
            self.exercise_name = plan[0]

    def avatar_subject(self):
        """The body model the 3-D view shows: the virtual patient's subject, else a
        mid-sized default (S3) on the device's arm side."""
        from tracking.body.subject import load_subject

        info = self.runner.info if self.runner is not None else None
        name = self.config.subject_file or (self.config.subject if self.config.source[0] == "sim" else "S3")
        subject = load_subject(name)
        if info is not None and subject.arm_side != info.arm_side:
            subject = subject.with_side(info.arm_side)
        return subject

    def setup_view3d(self) -> None:
        """Build the 3-D scene for the running session (after calibration)."""
        view = self.get_view3d()
        r = self.runner
        if view is None or r is None or r.exercise is None:
            return
        try:
            view.setup(self.avatar_subject(), r.level, r.exercise.path.centre, r.calibration.nominal,
                       r.info.robot_kind, r.info.params.get("cuff_to_elbow_m", 0.07))
        except Exception as exc:  # the game plays on without its 3-D view
            self._view3d_failed = f"3-D view off: {exc}"
            print(f"warning: {self._view3d_failed}")

    # -- sessions -----------------------------------------------------------------------------
    def level(self):
        from tracking.level import load_level

        return load_level(self.exercise_name)

    def session_dir(self) -> Path:
        """The folder of the next session, created and checked writable before the session
        starts (``writable_folder``). ``--out`` as given (refused when it holds a session
        and ``overwrite`` is off; a later session of the same interactive run goes beside it,
        ``DIR-2``); else a new folder ``sessions/<date>-<time>-<exercise>`` in the patient's
        data folder."""
        if self.config.out:
            out = Path(self.config.out)
            if out.is_file():
                raise ValueError(f"--out {out}: is a file; expected a folder for the session")
            if not (self.config.overwrite or not (out / JSON_NAME).exists()):
                if self.last_session_dir is None:
                    raise ValueError(f"{out}: holds a session already ({JSON_NAME}); choose another --out "
                                     "or add --overwrite to replace it")
                out = fresh_folder(out, JSON_NAME)
            return writable_folder(out, "--out")
        import datetime as dt

        stamp = dt.datetime.now().strftime("%Y-%m-%d_%H%M%S")
        return writable_folder(fresh_folder(self.store.patient_dir(self.settings.name) / "sessions"
                                            / f"{stamp}-{self.exercise_name}", CSV_NAME), "session folder")

    def session_settings(self) -> PatientSettings:
        """The patient's settings with this session's overrides (command line), validated;
        the stored profile keeps its own values."""
        settings = self.settings
        for key, value in self.config.overrides.items():
            settings = with_value(settings, key, value, where="command line")
        return settings

    def start_session(self) -> None:
        """Open the source, make the tracker and the runner (calibration starts)."""
        from game.runner import LevelEnd, PlayFor, SessionRunner, UntilSourceEnds, UpToSourceEnd
        from game.sources import open_game_source

        level = self.level()
        out = self.session_dir()
        self.fault, self.record_errors = None, []  # of this session, not the one before
        # the virtual patient uses the arm the therapist set for this patient (unless --arm);
        # without a patient (guest) the subject's own arm (a left-armed --subject-file stays left)
        has_patient = bool(self.config.patient) or self.settings.name != "guest"
        cfg = (self.config if self.config.arm or not has_patient
               else replace(self.config, arm=self.settings.arm_side))
        if cfg.source and cfg.source[0] == "lsl" and not cfg.extra.get("record"):
            # a live session keeps what it received (replayable, survives a crash): OUT/sensors
            cfg = replace(cfg, extra={**cfg.extra, "record": str(fresh_folder(out / "sensors"))})
        opened = open_game_source(cfg, level)
        source, meta = opened.source, opened.meta
        (out / "screens").mkdir(parents=True, exist_ok=True)
        for old in (out / "screens").glob("*.png"):  # screenshots of the session --overwrite replaces
            old.unlink()
        settings = self.session_settings()
        if source.info.robot_kind != settings.robot_kind or source.info.arm_side != settings.arm_side:
            # the device is what it is: follow it, and record it in the session's settings
            settings = replace(settings, robot_kind=source.info.robot_kind, arm_side=source.info.arm_side)
        if meta["kind"] == "lsl" and self.game_events is None:
            from game.events import LslGameEvents

            self.game_events = LslGameEvents(source.info.name)
        # the play's length: --duration, else the therapist's session length
        duration = self.config.duration if self.config.duration is not None else settings.session_duration_s
        if duration is not None:
            end = PlayFor(duration)
        elif self.config.headless and meta["kind"] == "sim":
            end = UntilSourceEnds()  # the scripted virtual patient's whole session
        else:
            end = LevelEnd()
        if meta["kind"] in ("replay", "lsl"):
            # a replay plays what was recorded, a live device ends its session by its session-end
            # marker (as the player may end play): both ends are planned (docs/game.md); a live
            # device lost too long ends for a fault (LiveSource.end_reason)
            end = UpToSourceEnd(end)
        self.runner = SessionRunner(source, settings, level, out_dir=out, source_meta=meta,
                                    path_centre=opened.path_centre, end=end, game_events=self.game_events)
        self.live_patient = opened.live_patient
        self.runner_t0_ms = self.loop.game_ms
        self.audio = AudioFeedback(self.audio_player(), volume=settings.audio_volume, muted=settings.audio_muted,
                                   log=self.runner.audio_cues)
        self.last_session_dir = out
        if self.view3d is not None:
            self.view3d.reset()

    def audio_player(self):
        """The sound output (``game.audio``), opened once; silent without an audio device."""
        if self._audio_player is None:
            self._audio_player = open_player()
            if isinstance(self._audio_player, SilentPlayer) and not self.config.headless:
                print(f"warning: {self._audio_player.reason}")
        return self._audio_player

    def runner_time(self) -> float:
        """The running session's time, s (what the next advance_runner brings it to)."""
        return (self.loop.game_ms + STEP_MS - self.runner_t0_ms) / 1000.0

    def advance_runner(self, target=None, lean: bool = False) -> None:
        """Bring the runner to the current game time. A live virtual patient first gets
        the player's input (hand target (3,) m in R or None, lean)."""
        if self.runner is None:
            return
        t = self.runner_time()
        if self.live_patient is not None:
            self.live_patient.push_input(t + (self.runner.t_first or 0.0), target, lean)
        self.runner.advance_to(t)

    def finish_session(self, reason: str | None = None) -> dict:
        """Write session.json, the report and the history; adapt the difficulty (a complete
        session only). reason: how the session was cut short (Esc during calibration, the
        display lost), None when it ended normally."""
        from game import report
        from game.history import history_entry

        runner = self.runner
        self.runner = None  # whatever fails below, the session is closed once
        self.live_patient = None
        data = runner.close(reason)  # never raises for a file it cannot write: record_errors
        self.record_errors = list(runner.record_errors)
        if runner.fault is not None and self.fault is None:  # the source ended for a fault (a device lost too long)
            self.fault = runner.fault  # (end_for_fault's reason, when given, already says it)
        out = runner.out_dir
        if self.game_events is not None:
            c = data["counts"]
            self.game_events.publish("game-end", None, cycles=c["cycles"], proper=c["proper"],
                                     compensatory=c["compensatory"], score=data["score"])
        if not self.record_errors:  # the report is built from the session files: only from complete ones
            release_free_memory()  # what the session freed, before the report's peak
            try:
                report.build_report(out)
            except Exception as exc:  # the session files are written; a report problem must not lose them
                print(f"warning: report not written: {exc}")
        if self.config.patient or self.settings.name != "guest":
            try:
                self.store.append_history(self.settings.name, history_entry(data, out, self.store.data_dir))
            except OSError as exc:
                self.record_errors.append(f"history: {exc}")
            after = data["difficulty"]["after"]
            if after != self.settings.difficulty:
                self.settings = replace(self.settings, difficulty=after)
                try:
                    self.store.save(self.settings)
                except (SettingsError, OSError) as exc:
                    print(f"warning: settings not saved: {exc}")
        if self.record_errors:  # what the caller tells the user (the files themselves could not say it)
            data = {**data, "not_written": list(self.record_errors)}
        self.last_session = data
        if not self.config.headless and data["complete"]:
            self.follow_plan(after=self.exercise_name)
        return data


def window_flags(config: PlayConfig) -> int:
    """The window's flags: resizable (or fullscreen), its content drawn at ``config.size``
    and scaled into it (``game.window.ScaledWindow``); 0: an invisible surface of the drawn
    size, nothing to scale."""
    if config.headless or pygame.display.get_driver() in ("dummy", "offscreen"):
        return 0
    return pygame.FULLSCREEN if config.fullscreen else pygame.RESIZABLE


def fresh_folder(path: Path, marker: str = "header.json") -> Path:
    """``path``, or ``path-2``, ``path-3``, ... when the file ``marker`` is already there (a
    recording's header.json: never overwritten, a live session cannot be repeated; a
    session's file)."""
    k, candidate = 1, Path(path)
    while (candidate / marker).exists():
        k += 1
        candidate = Path(f"{path}-{k}")
    return candidate

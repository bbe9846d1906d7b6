"""The game's sensor source, from the play options (``--source sim | replay PATH | lsl``).

The source itself comes from ``tracking.sources.select.open_source``. For the virtual
patient the game also knows the set-up: where the suitcase (the path) stands in the
robot frame, as the therapist measures it when the robot is calibrated to the box
(Sec. 4.2 of Passon et al. 2020); for other sources the path is placed from the
nominal shoulder (``game.exercise.session_path``) unless the source reports it.

Interactive play with ``--source sim`` drives the virtual patient live
(the registry's "live-patient", ``tracking.sources.registry``: the mouse moves the hand, a
held Shift key leans the trunk);
``--scripted`` plays the scripted profile instead, as headless runs do.

``--device exoskeleton`` (``config.extra["device"]``, ``tracking.sources.select``) seats
the same scripted patient in the exoskeleton with its two cameras
(the registry's "exoskeleton"), in the level's robot frame: the
path centre is the level's placement, as for the cable robot. The live (mouse-driven)
patient exists for the cable robot only: interactive exoskeleton play shows the scripted
patient.

The simulated session lasts the play time plus the calibration allowance of its device
(``CALIBRATION_ALLOWANCES_S``). The cable robot's is the longest calibration the game waits
for (``game.calibration_phase.MAX_CALIBRATION_S``) and a margin, so that its session never
runs out before the planned play, however long faults keep the inertial tracker from
converging (the calibration gives up first, and says so): its samples are made as they are
taken, so the unused rest costs only the session's survey (0.15 s of CPU for 150 s more).
The exoskeleton's is 8 s (its optical tracker is ready after the 3-s hold): its session
simulates all of its kinematics up front (0.06 s of CPU per simulated second), so it is not
lengthened for faults; a source that runs out before the planned play ends the session
``complete: false`` with the reason (``game.runner.PlayEnd.short_of_plan``).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from game.calibration_phase import MAX_CALIBRATION_S
from tracking.hal import HasTruth

# s of simulated session before play, per simulated device: the cable robot's the longest
# calibration and a margin for the state that starts play (0.01-0.04 s: 5 s is ample)
CALIBRATION_ALLOWANCE_S = MAX_CALIBRATION_S + 5.0
CALIBRATION_ALLOWANCES_S = {"end-effector": CALIBRATION_ALLOWANCE_S, "exoskeleton": 8.0}


def play_device(config) -> str:
    """The simulated device of the play options (``--device``; default end-effector)."""
    from tracking.sources.select import DEFAULT_DEVICE

    return config.extra.get("device") or DEFAULT_DEVICE


def source_namespace(config, level) -> argparse.Namespace:
    duration = None
    if config.duration is not None:
        duration = float(config.duration) + CALIBRATION_ALLOWANCES_S.get(play_device(config), CALIBRATION_ALLOWANCE_S)
    return argparse.Namespace(level=level.source or level.name, exercise=level.name, subject=config.subject,
                              subject_file=config.subject_file, profile=config.profile, seed=config.seed,
                              sensor_file=config.sensor_file, duration=duration, arm=config.arm, **config.extra)


class SteeredPatient(HasTruth, Protocol):
    """A simulated patient the player steers (the sources registry's "live-patient"): a
    source whose hand target and lean come from the game's input, once per game step."""

    @property
    def path(self):
        """The exercise path it follows (``tracking.paths.Path``; ``centre`` (3,) m in R)."""
        ...

    def push_input(self, t: float, target: np.ndarray | None, lean: bool) -> None:
        """The input at source time ``t`` s: hand target (3,) m in R (None: keep the last),
        lean (the trunk and girdle carry the hand)."""
        ...


@dataclass
class GameSource:
    """The session's source; meta: what session.json records about it; path_centre: (3,)
    m in R where the set-up places the path, or None (from the source's info or the
    shoulder); live_patient: the live virtual patient the player steers (``SteeredPatient``,
    the source or the one it records), or None."""

    source: HasTruth
    meta: dict = field(default_factory=dict)
    path_centre: np.ndarray | None = None
    live_patient: SteeredPatient | None = None


def open_game_source(config, level) -> GameSource:
    """The source of the play options. With ``--record DIR`` (``config.extra["record"]``)
    the samples are also recorded there (``tracking.sources.recorder.tee_source``),
    replayable with ``--source replay DIR``."""
    opened = _open(config, level)
    if config.extra.get("record"):
        opened.meta["recording"] = str(config.extra["record"])
    return opened


def mouse_drives(config) -> bool:
    """Whether the player moves the virtual patient with the mouse (interactive play of the
    cable robot with ``--source sim``, not ``--scripted``)."""
    return (config.source[0] == "sim" and not config.headless and not config.scripted
            and play_device(config) == "end-effector")


def _open(config, level) -> GameSource:
    from tracking.sources.select import open_source, parse_source_spec

    kind, path = parse_source_spec(config.source)
    if kind == "sim" and mouse_drives(config):
        # interactive play with the virtual patient: the mouse moves its hand
        from tracking.sources.registry import open_simulated

        smoothing = {} if config.hand_smoothing_s is None else {"smoothing_s": config.hand_smoothing_s}
        patient = open_simulated("live-patient", config.subject_file or config.subject, level, config.seed, config.arm,
                                 **smoothing)
        meta = {"kind": "live", "subject": config.subject_file or config.subject, "seed": config.seed}
        centre = np.asarray(patient.path.centre, dtype=float)
        source = patient
        if config.extra.get("record"):
            from tracking.sources.recorder import tee_source

            source = tee_source(patient, config.extra["record"])
        return GameSource(source, meta, centre, patient)
    source = open_source(config.source, source_namespace(config, level))
    meta = {"kind": kind}
    if kind == "replay":
        meta["path"] = path
    if kind == "sim":
        # the path centre is the level's placement, which the simulated set-up reports in
        # its info (params path_centre_*_m), as a real robot calibrated to the box would
        meta.update(subject=config.subject_file or config.subject, profile=config.profile, seed=config.seed,
                    device=play_device(config))
    return GameSource(source, meta)

"""The simulated sources by name: how the layers above the simulation open it.

The simulation (``tracking/sim``: the virtual patient, its sensor models and its sources)
sits below the sources layer; the command line (``select``), the evaluation, the game and
the bench open a simulated source here by the name of what it simulates, so none of them
imports the simulation. Each entry is a "module:factory" string resolved with importlib
when the source is opened (as ``tracking.state.TRACKERS`` names the trackers), so the
simulator and PyBullet load only when a simulated source is asked for.

- "end-effector": the scripted patient on the cable robot with the upper-arm IMU
  (``SimulatedSource(subject, profile, level, seed, sensors, duration, arm_side)``);
- "exoskeleton": the scripted patient playing a level in the exoskeleton with two RGB-D
  cameras (``exercise_exo_source(subject, profile, level, seed, duration, ...)``);
- "exoskeleton-dataset": the same device performing a movement dataset of the optical
  paper's Table 2 (``dataset_exo_source(dataset, subject, seed, samples | duration,
  ideal_cameras, marker_shift, parallel_render)``);
- "live-patient": the mouse-driven patient on the cable robot
  (``open_live_patient(subject, level, seed, arm_side, smoothing_s)``, with ``push_input``:
  its sensor models in a worker process where one may be forked, a ``LiveSource`` then);
- "end-effector-motion", "exoskeleton-motion": recorded human motion (marker files) on the
  cable robot or in the exoskeleton (``tracking.sim.mocap.sources``: files, static,
  marker_map, arm_side, seed, options as ``MotionOptions`` fields).
"""
from __future__ import annotations

import importlib
from typing import Any

from tracking.hal import SensorSource

SIMULATED_SOURCES: dict[str, str] = {
    "end-effector": "tracking.sim.source:SimulatedSource",
    "exoskeleton": "tracking.sim.exo_source:exercise_exo_source",
    "exoskeleton-dataset": "tracking.sim.exo_source:dataset_exo_source",
    "live-patient": "tracking.sim.live_patient_worker:open_live_patient",
    "end-effector-motion": "tracking.sim.mocap.sources:recorded_end_effector_source",
    "exoskeleton-motion": "tracking.sim.mocap.sources:recorded_exoskeleton_source",
}

# Named things of the simulation the evaluation asks for beside its sources.
MOVEMENT_DATASETS = "tracking.sim.optical_movements:TABLE2"
CALIBRATION_FIXTURE = "tracking.sim.calibration_fixture:calibration_object_frames"
MOTION_GROUPS = "tracking.sim.mocap.sources:motion_groups"
MOTION_OPTIONS = "tracking.sim.mocap.recorded_motion:MotionOptions"


def _resolve(spec: str) -> Any:
    module_name, attribute = spec.split(":")
    return getattr(importlib.import_module(module_name), attribute)


def open_simulated(name: str, *args, **options) -> SensorSource:
    """The simulated source ``name`` (a key of SIMULATED_SOURCES) built from its factory's
    arguments; the factory raises ValueError naming a bad option."""
    if name not in SIMULATED_SOURCES:
        raise ValueError(f"simulated source {name!r}: expected one of {', '.join(SIMULATED_SOURCES)}")
    return _resolve(SIMULATED_SOURCES[name])(*args, **options)


def movement_datasets() -> tuple[str, ...]:
    """The names of the optical paper's Table 2 movements the exoskeleton simulation
    performs ("SAbAd", "SFE", "SIR", "COMB"), in the table's order."""
    return tuple(_resolve(MOVEMENT_DATASETS))


def calibration_object_frames(source: SensorSource, camera_id: str, n: int = 20):
    """Frames of the calibration object held at a known pose in front of one camera of a
    simulated exoskeleton source: (list of CameraFrame, T_obj^l (4, 4)); see
    ``tracking.sim.calibration_fixture``."""
    return _resolve(CALIBRATION_FIXTURE)(source, camera_id, n)


def motion_groups(paths, static=None, marker_map=None, arm_side=None) -> dict[str, list[str]]:
    """{arm side: marker files} of recorded-motion files or folders
    (``tracking.sim.mocap.sources.motion_groups``): one session per arm."""
    return _resolve(MOTION_GROUPS)(paths, static, marker_map, arm_side)


def motion_options(**fields):
    """The options of a recorded-motion source (``tracking.sim.mocap.recorded_motion.MotionOptions``;
    a bad field raises ValueError naming it)."""
    return _resolve(MOTION_OPTIONS)(**fields)

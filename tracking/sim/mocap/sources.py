"""Recorded motion as simulated sources: the cable robot with the IMU, and the exoskeleton.

Opened by name through ``tracking.sources.registry`` ("end-effector-motion",
"exoskeleton-motion"), like the scripted patient. ``motion_groups`` expands folders and
groups marker files by the arm they move, so that a command can make one session per arm.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from tracking.sim.exo_source import ExoSimConfig, SimulatedExoSource
from tracking.sim.mocap.recorded_motion import MotionOptions, RecordedMotion
from tracking.sim.mocap.trajectories import READERS
from tracking.sim.mocap.trials import load_trials
from tracking.sim.sensor_config import SensorConfig, load_sensor_config
from tracking.sim.source import SimulatedSource


def marker_files(paths: list[str | Path]) -> list[Path]:
    """The marker files named by ``paths``: files as given, folders expanded to their
    marker files (by suffix; a .csv only when it is a Vicon Trajectories export) without
    static trials (``*_static.*``), sorted."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.suffix.lower() in READERS and "_static." not in f.name
                           and (f.suffix.lower() != ".csv" or _is_vicon_csv(f)))
            if not found:
                raise ValueError(f"{p}: no marker files (.csv Vicon Trajectories, .trc, .c3d) in this folder")
            out += found
        else:
            out.append(p)
    return out


def _is_vicon_csv(path: Path) -> bool:
    with open(path, encoding="utf-8-sig", errors="replace") as f:
        return f.readline().strip().startswith("Trajectories")


def motion_groups(paths: list[str | Path], static: str | Path | None = None, marker_map: str | Path | None = None,
                  arm_side: str | None = None) -> dict[str, list[str]]:
    """{arm side: [marker files]} of ``paths`` (``marker_files``): every file's moving arm,
    or only ``arm_side``'s files when it is given."""
    groups: dict[str, list[str]] = {}
    for f in marker_files(paths):
        side = load_trials([f], static, marker_map).side
        groups.setdefault(side, []).append(str(f))
    if arm_side is not None:
        if arm_side not in groups:
            raise ValueError(f"--motion: no trial moves the {arm_side} arm (found: {sorted(groups) or 'none'})")
        return {arm_side: groups[arm_side]}
    return groups


def recorded_motion(files: list[str | Path], static: str | Path | None = None, marker_map: str | Path | None = None,
                    arm_side: str | None = None, options: MotionOptions | None = None) -> RecordedMotion:
    """``RecordedMotion`` of the marker files (folders expanded) of one arm."""
    return RecordedMotion(load_trials(marker_files(files), static, marker_map, arm_side), options)


def recorded_end_effector_source(files: list[str | Path], static: str | Path | None = None,
                                 marker_map: str | Path | None = None, arm_side: str | None = None, seed: int = 0,
                                 sensors: SensorConfig | str | Path | None = None,
                                 options: MotionOptions | None = None) -> SimulatedSource:
    """The cable robot and the upper-arm IMU on recorded motion. The synthetic soft-tissue
    model is off: the upper-arm frame rides on the recorded skin cluster, which carries the
    real soft-tissue motion (docs/real-motion.md)."""
    cfg = sensors if isinstance(sensors, SensorConfig) else load_sensor_config(sensors)
    cfg = replace(cfg, imu=replace(cfg.imu, soft_tissue=replace(cfg.imu.soft_tissue, enabled=False)))
    motion = recorded_motion(files, static, marker_map, arm_side, options)
    return SimulatedSource(seed=seed, sensors=cfg, motion=motion)


def recorded_exoskeleton_source(files: list[str | Path], static: str | Path | None = None,
                                marker_map: str | Path | None = None, arm_side: str | None = None, seed: int = 0,
                                options: MotionOptions | None = None,
                                config: ExoSimConfig = ExoSimConfig(windowed_render=False)) -> SimulatedExoSource:
    """The exoskeleton with its two RGB-D cameras following recorded motion. The exoskeleton
    is modelled for the right arm: a left arm's recording plays mirrored
    (``MotionOptions.mirror``). Whole images by default, as the evaluation's datasets
    (``dataset_exo_source``)."""
    opts = options or MotionOptions()
    trials = load_trials(marker_files(files), static, marker_map, arm_side)
    if trials.side == "left" and not opts.mirror:
        opts = replace(opts, mirror=True)
    motion = RecordedMotion(trials, opts)
    return SimulatedExoSource(subject=motion.subject, seed=seed, config=config, motion=motion)

"""BIDS motion export of a session (``python main.py export bids SESSION_DIR --out ROOT
[--subject ID]``): a BIDS 1.9 dataset (motion, BEP029) that BIDS tools read.

```
ROOT/dataset_description.json   Name, BIDSVersion, DatasetType, GeneratedBy
ROOT/participants.tsv           participant_id, arm_side (+ participants.json)
ROOT/sub-<ID>/motion/sub-<ID>_task-<level>_tracksys-game_run-<n>_motion.tsv   estimated points (m)
                     ..._tracksys-imu_run-<n>_motion.tsv      IMU gyr (rad/s), acc (m/s^2), when kept
                     ..._tracksys-robot_run-<n>_motion.tsv    the robot's cuff positions (m), when kept
                     ..._tracksys-<sys>_run-<n>_motion.json   SamplingFrequency, TaskName, channel counts ...
                     ..._tracksys-<sys>_run-<n>_channels.tsv  name component type tracked_point units reference_frame
                     ..._tracksys-<sys>_run-<n>_channels.json the reference frames
                     sub-<ID>_task-<level>_run-<n>_events.tsv (+ .json)  one row per cycle
```

``*_motion.tsv`` has no header, one row per sample at ``SamplingFrequency``, ``n/a``
where the game had no value; every tracking system starts at the same time (the
session's first tracking state), so the events' onsets (s) hold for all of them.

Privacy: the subject label is pseudonymous: ``--subject`` (letters and digits, e.g. from
the lab's key list) or, by default, ``p`` + 8 hex digits of the SHA-256 of the patient's
name (the same patient gets the same label in every export). Nothing of session.json is
copied (no patient name, settings or paths); an ID that contains the patient's name is
refused. A second export of the same subject and task becomes the next run.
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np

from game.export.session_data import SessionData, Track, on_grid

BIDS_VERSION = "1.9.0"
FRAMES = {
    "robot": "robot frame R of the rehabilitation robot: x right, y forward (away from the patient), z up; origin "
             "the robot's reference point",
    "sensor": "the IMU's sensor frame (gyroscope and accelerometer axes)",
}


def pseudonym(patient: str) -> str:
    """The default subject label of a patient: ``p`` + 8 hex digits of SHA-256(name)."""
    return "p" + hashlib.sha256(patient.encode("utf-8")).hexdigest()[:8]


def check_subject(subject: str, patient: str) -> str:
    if not re.fullmatch(r"[A-Za-z0-9]+", subject or ""):
        raise ValueError(f"--subject: expected a BIDS label of letters and digits, got {subject!r}")
    name_parts = [p for p in re.split(r"[^A-Za-z0-9]+", patient.lower()) if len(p) >= 3 and p != "guest"]
    if any(p in subject.lower() for p in name_parts):
        raise ValueError(f"--subject {subject!r}: contains the patient's name; use a pseudonymous id")
    return subject


def _cell(v: float) -> str:
    return "n/a" if not math.isfinite(v) else repr(float(v))


def _tsv(path: Path, header: list[str] | None, rows) -> None:
    lines = ([("\t".join(header))] if header else []) + ["\t".join(str(c) for c in r) for r in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _json(path: Path, obj: dict) -> None:
    path.write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")


def _systems(data: SessionData) -> list[tuple[str, Track, list[tuple[str, str, str, str, str, np.ndarray]]]]:
    """(tracksys, grid, channels (name, component, type, tracked point, unit, values))."""
    pts = data.points
    game = [(f"{p}_{a}", a, "POS", p, "m", v[:, i]) for p, v in pts.columns.items() for i, a in enumerate("xyz")]
    out = [("game", pts, game)]
    if data.imu is not None:
        imu = [(f"{q}_{a}", a, typ, "upper_arm_imu", unit, data.imu.columns[q][:, i])
               for q, typ, unit in (("gyr", "GYRO", "rad/s"), ("acc", "ACCEL", "m/s^2")) for i, a in enumerate("xyz")]
        out.append(("imu", data.imu, imu))
    if data.cuffs is not None:
        cuffs = [(f"{p}_{a}", a, "POS", p, "m", data.cuffs.columns[p][:, i])
                 for p in ("wrist_cuff", "proximal_cuff") for i, a in enumerate("xyz")]
        out.append(("robot", data.cuffs, cuffs))
    return out


def _next_run(folder: Path, stem: str) -> int:
    runs = [int(m.group(1)) for f in folder.glob(f"{stem}_run-*_events.tsv")
            if (m := re.search(r"_run-(\d+)_events\.tsv$", f.name))]
    return max(runs, default=0) + 1


def write_bids(data: SessionData, root: str | Path, subject: str | None = None) -> dict:
    """Write ``data`` into the BIDS dataset at ``root`` (created or extended). Returns
    {"subject", "run", "files": [paths written]}."""
    root = Path(root)
    patient = str(data.session.get("patient") or "")
    subject = check_subject(subject if subject is not None else pseudonym(patient), patient)
    task = data.task
    motion = root / f"sub-{subject}" / "motion"
    motion.mkdir(parents=True, exist_ok=True)
    run = _next_run(motion, f"sub-{subject}_task-{task}")
    stem = f"sub-{subject}_task-{task}_run-{run}"
    files: list[Path] = []
    t0 = float(data.points.t[0])
    info = data.session.get("source", {}).get("info", {})
    simulated = data.session.get("source", {}).get("kind") == "sim"
    for sys_name, track, chans in _systems(data):
        base = motion / f"sub-{subject}_task-{task}_tracksys-{sys_name}_run-{run}"  # BIDS entity order
        values = np.column_stack([c[5] for c in chans])
        _tsv(Path(f"{base}_motion.tsv"), None, [[_cell(v) for v in row] for row in values])
        _tsv(Path(f"{base}_channels.tsv"), ["name", "component", "type", "tracked_point", "units", "reference_frame"],
             [[n, comp, typ, point, unit, "sensor" if typ in ("GYRO", "ACCEL") else "robot"]
              for n, comp, typ, point, unit, _ in chans])
        frames = {"sensor" if c[2] in ("GYRO", "ACCEL") else "robot" for c in chans}
        _json(Path(f"{base}_channels.json"), {"reference_frame": {
            "LongName": "reference frame", "Levels": {f: {"Description": FRAMES[f]} for f in sorted(frames)}}})
        types = [c[2] for c in chans]
        _json(Path(f"{base}_motion.json"), {
            "TaskName": task,
            "TaskDescription": f"{data.session['level'].get('title', task)}: trace the exercise path with the hand "
                               f"while the game judges each cycle proper or compensatory",
            "SamplingFrequency": float(track.rate),
            "TrackingSystemName": {"game": "rehab-game tracker estimates", "imu": "upper-arm IMU",
                                   "robot": "end-effector robot cuffs"}[sys_name],
            "Manufacturer": "rehab-game virtual patient (simulation)" if simulated else "n/a",
            "RecordingDuration": float(len(track.t) / track.rate),
            "MotionChannelCount": len(chans),
            "POSChannelCount": types.count("POS"),
            "GYROChannelCount": types.count("GYRO"),
            "ACCELChannelCount": types.count("ACCEL"),
            "TrackedPointsCount": len({c[3] for c in chans}),
            "MissingValues": "n/a",
            "SubjectArtefactDescription": "n/a",
            "StartTime": float(track.t[0] - t0),
        })
        files += [Path(f"{base}_{s}") for s in ("motion.tsv", "channels.tsv", "channels.json", "motion.json")]
    events = Path(motion / f"{stem}_events.tsv")
    _tsv(events, ["onset", "duration", "trial_type", "cycle", "verdict", "fraction_outside", "max_displacement_m"],
         [[_cell(round(c["t_start"] - t0, 6)), _cell(round(c["t_end"] - c["t_start"], 6)), "cycle", c["index"], c["verdict"],
           _cell(_float(c.get("fraction_outside"))), _cell(_float(c.get("max_displacement_m")))]
          for c in data.session["cycles"]])
    _json(events.with_suffix(".json"), {
        "trial_type": {"Description": "one motion cycle of the exercise path"},
        "cycle": {"Description": "cycle number in the session (1-based)"},
        "verdict": {"Description": "the game's verdict", "Levels": {
            "proper": "the shoulder stayed within the tolerance", "compensatory": "the shoulder left the tolerance "
            "longer than allowed (trunk or shoulder-girdle compensation)", "unjudged": "too little tracking to judge"}},
        "fraction_outside": {"Description": "share of the cycle the shoulder was outside the tolerance", "Units": "1"},
        "max_displacement_m": {"Description": "largest shoulder displacement from the nominal shoulder", "Units": "m"},
    })
    files += [events, events.with_suffix(".json")]
    files += _dataset_files(root, subject, info.get("arm_side", "n/a"))
    return {"subject": subject, "run": run, "files": [str(f) for f in files]}


def _float(v) -> float:
    return math.nan if v is None else float(v)


def _dataset_files(root: Path, subject: str, arm_side: str) -> list[Path]:
    desc = root / "dataset_description.json"
    if not desc.exists():
        _json(desc, {"Name": "Rehabilitation training game sessions (upper-limb, shoulder compensation)",
                     "BIDSVersion": BIDS_VERSION, "DatasetType": "raw",
                     "GeneratedBy": [{"Name": "rehab-game", "Description": "python main.py export bids"}]})
    participants = root / "participants.tsv"
    rows = []
    if participants.exists():
        rows = [line.split("\t") for line in participants.read_text(encoding="utf-8").splitlines()[1:] if line]
    if not any(r[0] == f"sub-{subject}" for r in rows):
        rows.append([f"sub-{subject}", arm_side])
    _tsv(participants, ["participant_id", "arm_side"], rows)
    _json(root / "participants.json", {"arm_side": {"Description": "the trained arm", "Levels": {
        "right": "right arm", "left": "left arm"}}})
    readme = root / "README"
    if not readme.exists():
        readme.write_text("Sessions of the rehabilitation training game exported with `python main.py export bids`.\n"
                          "Subject labels are pseudonyms; see docs/exchange-formats.md of the game.\n", encoding="utf-8")
    return [desc, participants, root / "participants.json", readme]

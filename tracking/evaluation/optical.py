"""Evaluation of the optical-exoskeleton tracking (Cortes et al., sections 3.4-4.3).

    python main.py evaluate optical --out DIR [--json FILE] [--quick]
    python main.py evaluate optical --source replay DIR [--method default|paper|exoskeleton-angles]
        [--truth DIR] [--calibration FILE|sim] [--json FILE]

Runs the virtual patient in the exoskeleton through the four datasets of Table 2 and
compares four pipelines against the simulation's truth, frame by frame at the cameras'
exposure times: the paper's (bounding-box centres, one depth pixel, Eq. 4-5, latest
encoder sample), the improved one (sub-pixel centroids, plate-plane depth, Kabsch,
alpha-beta smoothing in the camera frame, encoder extrapolation), the RGB-only variant
(cv2.solvePnP, IPPE square) and the exoskeleton-angle baseline (encoders only).

Calibration first: camera-to-link transforms from a calibration object (section 3.3.2),
then the functional GH-centre fit of m1 relative to m0 over the CAL movement; its error
against the truth is reported. Tables 5 and 6 use the calibrated camera mounts and, like
the paper, known marker-to-joint transforms; a further row repeats the improved pipeline
with the functionally calibrated GH centre.

Sensitivity (section 3.5, Table 3/4): marker m0 translated along +X, -Y, +Z of the GH CS
(q1-q3) and m1 along -X, +Y, -Z of the elbow CS (q4-q6), 0-20 mm in 2 mm steps. The drift
is applied as its equivalent error in T_G^m0 / T_elw^m1 (the estimate from a moved marker
with the unchanged transform) on the improved pipeline's marker poses; images are not
re-rendered, so the paper's second-order perspective effects (its Figs. 14-17 (b), q5)
are absent there. A check re-renders SFE with each marker really moved by 20 mm
(``rendered_drift_check``) and lists both in table6.md. S = d ln F / d ln q by backward differences on the grid (Eq. 11).

Writes into DIR: results.json, table5.md, table6.md, sensitivity.csv, fig13_boxplots.png,
fig14_SAbAd.png .. fig17_COMB.png.

With ``--source replay DIR`` instead of ``--out``: one recording (``simulate --device
exoskeleton``, ``record``, ``publish --device exoskeleton``) through the online tracker of
``--method`` (``tracking.state.make_tracker``), compared with its optical truth
(``tracking.truth.optical``, DIR/optical_truth/ or ``--truth``) by the same error
computation as the full evaluation (``pipeline_errors``); prints the figures as JSON.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from tracking.evaluation import metrics as M

PIPELINES = ("paper", "improved", "rgb_only", "exoskeleton")
Q_AXES = {"q1": ("m0", np.array([1.0, 0, 0])), "q2": ("m0", np.array([0, -1.0, 0])),
          "q3": ("m0", np.array([0, 0, 1.0])), "q4": ("m1", np.array([-1.0, 0, 0])),
          "q5": ("m1", np.array([0, 1.0, 0])), "q6": ("m1", np.array([0, 0, -1.0]))}
Q_LEVELS = np.arange(0, 0.0201, 0.002)  # Table 4: 0 to 20 mm, 2 mm steps
FIGURE_NUMBER = {"SAbAd": 14, "SFE": 15, "SIR": 16, "COMB": 17}


def add_arguments(p: argparse.ArgumentParser) -> None:
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--out", help="output folder of the full evaluation (the paper's tables and figures)")
    what.add_argument("--source", nargs="+", metavar="KIND",
                      help="replay DIR: evaluate one recording (simulate --device exoskeleton, record, publish) "
                           "against its optical truth instead of the full evaluation")
    p.add_argument("--json", default=None, help="also write the summary figures to this JSON file")
    from tracking.state import TRACKERS

    p.add_argument("--method", choices=sorted(TRACKERS["exoskeleton"]), default="default",
                   help="--source: the tracker variant (make_tracker): default (improved pipeline), paper, "
                        "exoskeleton-angles (encoders only)")
    p.add_argument("--truth", metavar="DIR", default=None,
                   help="--source: the optical truth to compare with (DIR/optical_truth/, as publish --device "
                        "exoskeleton --out DIR writes it); default: the recording's own")
    p.add_argument("--calibration", metavar="FILE", default=None,
                   help="--source: the tracker's calibration (OpticalCalibration JSON), or 'sim': calibrate as the "
                        "full evaluation does (calibration object and CAL movement of the truth's simulated subject "
                        "and seed); default: the source's design values")
    p.add_argument("--quick", action="store_true", help="short datasets (300 samples) for a smoke run")
    p.add_argument("--subject", default="S1", help="virtual subject (S1..S5 or a TOML file)")
    p.add_argument("--seed", type=int, default=0)


def rms(x) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")


def calibrate(subject, seed: int, quick: bool):
    """Camera-to-link calibration and functional GH-centre fit; returns
    (calibration with calibrated mounts and known marker transforms, GH-calibrated
    variant, report dict)."""
    from tracking.geometry.se3 import inv_T
    from tracking.optical.calibration import camera_to_link, functional_joint_centre
    from tracking.optical.markers import detect_marker_improved
    from tracking.optical.tracker import make_optical_tracker
    from tracking.sources.simulated_exo import SimulatedExoSource

    src = SimulatedExoSource("CAL", subject, samples=200 if quick else None, seed=seed + 100)
    tr = src.truth
    mounts, report = {}, {}
    for cam in ("r0", "r1"):
        frames, T_obj_link = src.calibration_object_frames(cam, n=20)
        dets = [detect_marker_improved(f.rgb, f.depth, src.intr) for f in frames]
        Ts = np.stack([d.T for d in dets if d.T is not None])
        mounts[cam] = camera_to_link(Ts, T_obj_link)
        err = inv_T(tr.cam_link[cam]) @ mounts[cam]
        design = inv_T(tr.cam_link[cam]) @ src.design.T_cam_link[cam]
        report[f"{cam}_mount_error_mm"] = 1000 * float(np.linalg.norm(err[:3, 3]))
        report[f"{cam}_mount_error_deg"] = float(np.degrees(np.arccos(np.clip((np.trace(err[:3, :3]) - 1) / 2, -1, 1))))
        report[f"{cam}_design_mount_error_mm"] = 1000 * float(np.linalg.norm(design[:3, 3]))
    cal = src.design.with_(T_cam_link=mounts)
    trk = make_optical_tracker(src.info, calibration=cal, keep_history=True)
    for s in src:
        trk.push(s)
    H = [h for h in trk.history if h.T_m0_E is not None and h.T_m1_E is not None]
    rel = np.stack([inv_T(h.T_m0_E) @ h.T_m1_E for h in H])
    c0, c1, res = functional_joint_centre(rel)
    true_c0 = tr.mounts["T_G_m0"][:3, 3]
    report["gh_centre_error_mm"] = 1000 * float(np.linalg.norm(c0 - true_c0))
    report["gh_fit_residual_mm"] = 1000 * res
    report["calibration_frames"] = len(H)
    T_G = cal.T_G_m0.copy()
    T_G[:3, 3] = c0
    trk.close()
    src.close()
    return cal, cal.with_(T_G_m0=T_G), report


TIME_TOLERANCE_S = 1e-3  # s: an estimate and a truth sample this close in time are the same frame


def match_times(t_est, t_true, tol: float = TIME_TOLERANCE_S) -> np.ndarray:
    """Per estimate time, the index of the nearest truth time (t_true increasing), or -1
    where none lies within ``tol`` s (a frame the truth does not cover)."""
    t_est = np.asarray(t_est, float)
    t_true = np.asarray(t_true, float)
    if not len(t_true) or not len(t_est):
        return np.full(len(t_est), -1, dtype=np.int64)
    j = np.clip(np.searchsorted(t_true, t_est), 1, max(len(t_true) - 1, 1))
    lo = np.clip(j - 1, 0, len(t_true) - 1)
    hi = np.clip(j, 0, len(t_true) - 1)
    k = np.where(np.abs(t_true[hi] - t_est) < np.abs(t_true[lo] - t_est), hi, lo)
    return np.where(np.abs(t_true[k] - t_est) <= tol, k, -1)


def pipeline_errors(history, truth, exo: bool = False, keep_poses: bool = False) -> dict:
    """Errors of one tracker's ``history`` (``FrameEstimate`` list) against the truth
    (``OpticalTruth`` or ``tracking.truth.optical.OpticalTruthRecord``), each estimate
    matched to the truth sample at its time (``match_times``): the camera frames, or for
    the exoskeleton-angle baseline (``exo``) the encoder samples.

    Returns valid_fraction (estimates with an arm pose / all estimates); e_m0, e_m1 (m,
    marker position errors in E, m0 only where it was seen, not held; not for ``exo``);
    e_pos (m), e_ori (rad): arm pose errors in the m0 frame (section 3.4.2, ``arm_errors``);
    gh_rms_deg: RMS of the GH angle errors (alpha, beta, gamma); unmatched: estimates
    without a truth sample. ``keep_poses``: also idx (truth indices of the estimates with
    a pose) and their T_m0_E, T_m1_E (for the sensitivity analysis)."""
    from tracking.optical.pose_chain import arm_errors, refer_to_acromion

    H = history
    k = match_times([h.t for h in H], truth.t_exo if exo else truth.t)
    matched = k >= 0
    T_m0_true = truth.exo_markers["m0"] if exo else truth.markers["m0"]
    arm_true = truth.exo_joints["arm"] if exo else truth.joints["arm"]
    # the arm referred to m0 (Eq. 10): frames with both (m0 lost too long: no reference)
    ok = np.array([h.T_arm_E is not None and h.T_m0_E is not None for h in H], dtype=bool)
    r = {"valid_fraction": float(ok.mean()) if len(ok) else 0.0, "unmatched": int((~matched).sum())}
    if not exo:
        for m, key in (("m0", "e_m0"), ("m1", "e_m1")):
            sel = [i for i, h in enumerate(H) if matched[i] and getattr(h, f"T_{m}_E") is not None
                   and (m == "m1" or h.status0 == "ok")]
            est = np.array([getattr(H[i], f"T_{m}_E")[:3, 3] for i in sel]).reshape(-1, 3)
            r[key] = np.linalg.norm(est - truth.markers[m][k[sel], :3, 3], axis=1)
    idx = np.nonzero(ok & matched)[0]
    if len(idx):
        kt = k[idx]
        est_m0 = np.stack([H[i].T_m0_E for i in idx])
        est_arm = np.stack([H[i].T_arm_E for i in idx])
        dp, da = arm_errors(refer_to_acromion(T_m0_true[kt], arm_true[kt]), refer_to_acromion(est_m0, est_arm))
        r["e_pos"], r["e_ori"] = dp, da
        gh_true = _gh_exo(truth, kt) if exo else truth.gh[kt]
        r["gh_rms_deg"] = np.degrees(np.sqrt(np.mean((np.stack([H[i].gh for i in idx]) - gh_true) ** 2, 0))).tolist()
        if keep_poses:
            r["idx"] = kt
            r["T_m0_E"], r["T_m1_E"] = est_m0, np.stack([H[i].T_m1_E for i in idx])
    return r


def run_dataset(name: str, subject, cal, cal_gh, seed: int, samples: int | None, ideal: bool = False):
    """One dataset through every pipeline; per-frame errors and the improved pipeline's
    marker poses (for the sensitivity analysis). ``ideal``: noise-free cameras (the
    article's V-REP sensors) and only the paper's pipeline, as a check of the simulation."""
    from tracking.optical.tracker import make_exoskeleton_angle_tracker, make_optical_tracker, make_paper_tracker
    from tracking.sources.simulated_exo import SimulatedExoSource

    from tracking.sim.cameras import PERFECT_COLOR, PERFECT_DEPTH

    noise = {"depth_noise": PERFECT_DEPTH, "color_noise": PERFECT_COLOR} if ideal else {}
    src = SimulatedExoSource(name, subject, samples=samples, seed=seed, **noise)
    tr = src.truth
    trackers = {"paper": make_paper_tracker(src.info, calibration=cal, keep_history=True)} if ideal else {
        "paper": make_paper_tracker(src.info, calibration=cal, keep_history=True),
        "improved": make_optical_tracker(src.info, calibration=cal, keep_history=True),
        "rgb_only": make_optical_tracker(src.info, calibration=cal, keep_history=True, detector="pnp"),
        "exoskeleton": make_exoskeleton_angle_tracker(src.info, calibration=cal, keep_history=True),
        "improved_gh_calibrated": make_optical_tracker(src.info, calibration=cal_gh, keep_history=True),
    }
    t0 = time.perf_counter()
    for s in src:
        for k in trackers.values():
            k.push(s)
    wall = time.perf_counter() - t0
    out = {"frames": len(tr.t), "wall_s": wall}
    for pname, k in trackers.items():
        r = pipeline_errors(k.history, tr, exo=pname == "exoskeleton", keep_poses=pname == "improved")
        out[pname] = r
        k.close()
    out["truth"] = tr
    src.close()
    return out


def _gh_exo(tr, idx):
    from tracking.optical.gh_angles import gh_angles

    R_G = tr.exo_joints["G"][idx, :3, :3]
    return gh_angles(R_G, tr.exo_joints["arm"][idx, :3, :3])


def sensitivity(res: dict, cal) -> dict:
    """F(q) = (e_pos, e_ori) RMS for each q_j and level (section 3.5)."""
    from tracking.optical.pose_chain import arm_errors, arm_pose, refer_to_acromion

    imp = res["improved"]
    tr = res["truth"]
    idx = imp["idx"]
    T_m0, T_m1 = imp["T_m0_E"], imp["T_m1_E"]
    G = T_m0 @ cal.T_G_m0
    E = T_m1 @ cal.T_elw_m1
    truth = refer_to_acromion(tr.markers["m0"][idx], tr.joints["arm"][idx])
    out = {}
    for qn, (marker, axis) in Q_AXES.items():
        pos, ori = [], []
        for q in Q_LEVELS:
            pG, pE = G[:, :3, 3].copy(), E[:, :3, 3].copy()
            if marker == "m0":
                pG += q * G[:, :3, :3] @ axis
            else:
                pE += q * E[:, :3, :3] @ axis
            T_arm = arm_pose(pG, pE, T_m1[:, :3, :3], cal.T_arm_m1[:3, :3])
            dp, da = arm_errors(truth, refer_to_acromion(T_m0, T_arm))
            pos.append(rms(dp))
            ori.append(rms(da))
        pos, ori = np.array(pos), np.array(ori)
        out[qn] = {"q_m": Q_LEVELS.tolist(), "e_pos_m": pos.tolist(), "e_ori_rad": ori.tolist(),
                   "S_pos": relative_sensitivity(Q_LEVELS, pos).tolist(),
                   "S_ori": relative_sensitivity(Q_LEVELS, ori).tolist()}
    return out


def rendered_drift_check(name: str, subject, cal, seed: int, samples: int, q: float = 0.02) -> dict:
    """The drift of section 3.5 with the marker really moved in the rendered scene (the
    article's procedure, perspective effects included), for each q_j at one level: arm
    position / orientation RMS of the improved pipeline, truth referred to the moved m0."""
    from dataclasses import replace

    from tracking.optical.tracker import make_optical_tracker
    from tracking.sources.simulated_exo import SimulatedExoSource

    out = {}
    for qn, (marker, axis) in Q_AXES.items():
        src = SimulatedExoSource(name, subject, samples=samples, seed=seed, marker_shift={marker: q * axis})
        trk = make_optical_tracker(src.info, calibration=cal, keep_history=True)
        for smp in src:
            trk.push(smp)
        H, tr = trk.history, src.truth
        statuses = sorted({f"{h.status0}/{h.status1}" for h in H if h.T_arm_E is None})
        moved = replace(tr, markers={**tr.markers, "m0": src.rendered_markers["m0"]})  # truth referred to the moved m0
        r = pipeline_errors(H, moved)
        out[qn] = {"e_pos_mm": 1000 * rms(r.get("e_pos", [])), "e_ori_deg": float(np.degrees(rms(r.get("e_ori", [])))),
                   "frames": len(r.get("e_pos", [])), "failures": statuses}
        trk.close()
        src.close()
    return out


def relative_sensitivity(q: np.ndarray, F: np.ndarray) -> np.ndarray:
    """S = d ln F / d ln q (Eq. 11) by backward differences; NaN at the first level."""
    S = np.full(len(q), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        S[1:] = (np.diff(F) / F[1:]) / (np.diff(q) / q[1:])
    return S


def _stats(x, scale) -> tuple[float, float]:
    x = np.asarray(x, float) * scale
    return (rms(x), float(np.std(x))) if x.size else (float("nan"), float("nan"))


def write_tables(out: Path, results: dict, cal_report: dict, ideal: dict | None = None) -> dict:
    lines5 = ["# Table 5: marker position RMS (SD) in E, mm", "",
              "| dataset | paper m0 | paper m1 | improved m0 | improved m1 | RGB-only m0 | RGB-only m1 | paper (article) m0 / m1 |",
              "|---|---|---|---|---|---|---|---|"]
    article5 = {"SAbAd": (0.89, 1.75), "SFE": (0.60, 1.97), "SIR": (0.88, 1.35), "COMB": (0.97, 3.24)}
    for name, r in results.items():
        cells = []
        for p in ("paper", "improved", "rgb_only"):
            for m in ("e_m0", "e_m1"):
                a, s = _stats(r[p][m], 1000)
                cells.append(f"{a:.2f} ({s:.2f})")
        lines5.append(f"| {name} | " + " | ".join(cells) + f" | {article5[name][0]:.2f} / {article5[name][1]:.2f} |")
    lines6 = ["# Table 6: upper-arm pose error in the m0 frame, RMS (SD)", "",
              "| dataset | pipeline | position mm | orientation deg | GH angles RMS (alpha, beta, gamma) deg | frames with pose |",
              "|---|---|---|---|---|---|"]
    for name, r in results.items():
        for p in PIPELINES + ("improved_gh_calibrated",):
            a, s = _stats(r[p].get("e_pos", []), 1000)
            b, t = _stats(np.degrees(r[p].get("e_ori", [])), 1)
            gh = ", ".join(f"{v:.2f}" for v in r[p].get("gh_rms_deg", []))
            lines6.append(f"| {name} | {p} | {a:.2f} ({s:.2f}) | {b:.2f} ({t:.2f}) | {gh} | {100 * r[p]['valid_fraction']:.1f} % |")
    for name, r in (ideal or {}).items():
        a, s = _stats(r.get("e_pos", []), 1000)
        b, t = _stats(np.degrees(r.get("e_ori", [])), 1)
        m0, _ = _stats(r.get("e_m0", []), 1000)
        m1, _ = _stats(r.get("e_m1", []), 1000)
        lines6.append(f"| {name} | paper, ideal cameras (check) | {a:.2f} ({s:.2f}) | {b:.2f} ({t:.2f}) | "
                      f"markers m0 {m0:.2f} / m1 {m1:.2f} mm | {100 * r['valid_fraction']:.1f} % |")
    lines6 += ["", "Article (mean of datasets): position 1.10 mm, orientation 0.89 deg.", "",
               "Calibration: " + ", ".join(f"{k} = {v:.3g}" for k, v in cal_report.items())]
    (out / "table5.md").write_text("\n".join(lines5) + "\n")
    (out / "table6.md").write_text("\n".join(lines6) + "\n")
    return {"table5": "\n".join(lines5), "table6": "\n".join(lines6)}


def figures(out: Path, results: dict, sens: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 4))
    specs = [("e_m0", 1000, "m0 position error (mm)"), ("e_m1", 1000, "m1 position error (mm)"),
             ("e_pos", 1000, "arm position error (mm)"), ("e_ori", 180 / np.pi, "arm orientation error (deg)")]
    for ax, (key, scale, label) in zip(axes, specs):
        data, labels = [], []
        for name, r in results.items():
            for p in ("paper", "improved"):
                data.append(np.asarray(r[p].get(key, []), float) * scale)
                labels.append(f"{name}\n{p}")
        ax.boxplot(data, showfliers=False)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=90, fontsize=7)
        ax.set_title(label, fontsize=9)
    fig.suptitle("Fig. 13: estimation errors per dataset (paper vs improved pipeline)")
    fig.tight_layout()
    fig.savefig(out / "fig13_boxplots.png", dpi=100)
    plt.close(fig)
    for name, s in sens.items():
        fig, axes = plt.subplots(2, 2, figsize=(10, 8))
        for qn, d in s.items():
            q = np.array(d["q_m"]) * 1000
            axes[0, 0].plot(q, np.array(d["e_pos_m"]) * 1000, label=qn)
            axes[0, 1].plot(q, np.degrees(d["e_ori_rad"]), label=qn)
            axes[1, 0].plot(q, d["S_pos"], label=qn)
            axes[1, 1].plot(q, d["S_ori"], label=qn)
        for ax, yl in zip(axes.flat, ("(a) arm position error (mm)", "(b) arm orientation error (deg)",
                                      "(c) S position", "(d) S orientation")):
            ax.set_xlabel("marker translation q (mm)")
            ax.set_ylabel(yl)
            ax.legend(fontsize=7)
        fig.suptitle(f"Fig. {FIGURE_NUMBER[name]}: sensitivity, {name}")
        fig.tight_layout()
        fig.savefig(out / f"fig{FIGURE_NUMBER[name]}_{name}.png", dpi=90)
        plt.close(fig)


def evaluate(out: Path, subject: str = "S1", seed: int = 0, quick: bool = False, log=print) -> dict:
    from tracking.sim.optical_movements import TABLE2

    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    cal, cal_gh, cal_report = calibrate(subject, seed, quick)
    log(f"calibration: {cal_report}")
    results, sens, ideal = {}, {}, {}
    for name in TABLE2:
        results[name] = run_dataset(name, subject, cal, cal_gh, seed, 300 if quick else None)
        sens[name] = sensitivity(results[name], cal)
        ideal[name] = run_dataset(name, subject, cal, cal_gh, seed, 300 if quick else 500, ideal=True)["paper"]
        log(f"{name}: {results[name]['frames']} frames in {results[name]['wall_s']:.1f} s")
    check = rendered_drift_check("SFE", subject, cal, seed, 200 if quick else 400)
    log(f"rendered drift check (SFE, 20 mm): {check}")
    write_tables(out, results, cal_report, ideal)
    with open(out / "table6.md", "a") as f:
        f.write("\nDrift of 20 mm with the marker moved in the rendered scene (SFE, improved pipeline) "
                "vs the equivalent transform error used for Figs. 14-17:\n\n"
                "| q | rendered: position mm | rendered: orientation deg | transform error: position mm | transform error: orientation deg | rendered frames (failures) |\n"
                "|---|---|---|---|---|---|\n")
        for qn, d in check.items():
            f.write(f"| {qn} | {d['e_pos_mm']:.2f} | {d['e_ori_deg']:.2f} | {1000 * sens['SFE'][qn]['e_pos_m'][-1]:.2f} | "
                    f"{np.degrees(sens['SFE'][qn]['e_ori_rad'][-1]):.2f} | {d['frames']} ({', '.join(d['failures']) or '-'}) |\n")
        f.write("\nA marker moved 20 mm along +Z of the GH CS (q3) or -X / -Z of the elbow CS (q4, q6) sinks "
                "into the simulated body and is not seen: only the transform-error version exists for those.\n")
    figures(out, results, sens)
    with open(out / "sensitivity.csv", "w") as f:
        f.write("dataset,q,q_mm,e_pos_mm,e_ori_deg,S_pos,S_ori\n")
        for name, s in sens.items():
            for qn, d in s.items():
                for i, q in enumerate(d["q_m"]):
                    f.write(f"{name},{qn},{1000 * q:.0f},{1000 * d['e_pos_m'][i]:.4f},"
                            f"{np.degrees(d['e_ori_rad'][i]):.4f},{d['S_pos'][i]:.4f},{d['S_ori'][i]:.4f}\n")

    def mean_over(p, key, scale):
        return float(np.mean([rms(np.asarray(results[n][p].get(key, []), float) * scale) for n in results]))

    drift = {qn: float(np.mean([np.degrees(sens[n][qn]["e_ori_rad"][-1]) for n in sens])) for qn in Q_AXES}
    summary = {
        "marker_rms_mm": {"m0": mean_over("improved", "e_m0", 1000), "m1": mean_over("improved", "e_m1", 1000)},
        "arm_position_rms_mm": mean_over("improved", "e_pos", 1000),
        "arm_orientation_rms_deg": {p: mean_over(p, "e_ori", 180 / np.pi) for p in PIPELINES},
        "drift20mm_orientation_rms_deg": max(drift.values()),
        "calibration_gh_error_mm": cal_report["gh_centre_error_mm"],
        "marker_rms_mm_by_pipeline": {p: {"m0": mean_over(p, "e_m0", 1000), "m1": mean_over(p, "e_m1", 1000)}
                                      for p in ("paper", "improved", "rgb_only")},
        "arm_position_rms_mm_by_pipeline": {p: mean_over(p, "e_pos", 1000) for p in PIPELINES + ("improved_gh_calibrated",)},
        "arm_orientation_rms_deg_gh_calibrated": mean_over("improved_gh_calibrated", "e_ori", 180 / np.pi),
        "drift20mm_orientation_rms_deg_by_q": drift,
        "valid_fraction": {p: float(np.mean([results[n][p]["valid_fraction"] for n in results])) for p in PIPELINES},
        "paper_ideal_cameras": {
            "marker_rms_mm": {m: float(np.mean([rms(np.asarray(ideal[n][f"e_{m}"]) * 1000) for n in ideal])) for m in ("m0", "m1")},
            "arm_position_rms_mm": float(np.mean([rms(np.asarray(ideal[n]["e_pos"]) * 1000) for n in ideal])),
            "arm_orientation_rms_deg": float(np.mean([rms(np.degrees(ideal[n]["e_ori"])) for n in ideal]))},
        "calibration": cal_report,
        "drift20mm_rendered_check_SFE": check,
        "quick": quick,
        "wall_s": time.perf_counter() - t0,
    }
    (out / "results.json").write_text(M.to_json(summary))
    return summary


def evaluate_source(source, truth, method: str = "default", calibration=None) -> dict:
    """Run the online tracker ``make_tracker(source.info, method=...)`` over ``source`` and
    compare it with ``truth`` (``pipeline_errors``). calibration: an OpticalCalibration, a
    JSON path or None (the source's design values). Returns the figures (mm, deg): marker
    m0 / m1 position RMS in E, arm position and orientation RMS in the m0 frame, GH angle
    RMS, the fraction of frames with a pose, the states' statuses and flags as counts."""
    from tracking.optical.calibration import OpticalCalibration
    from tracking.state import make_tracker

    if isinstance(calibration, (str, bytes)) or hasattr(calibration, "__fspath__"):
        calibration = OpticalCalibration.load(calibration)
    options = {"keep_history": True}
    if calibration is not None:
        options["calibration"] = calibration
    tracker = make_tracker(source.info, method=method, **options)
    status: dict[str, int] = {}
    flags: dict[str, int] = {}
    t0 = time.perf_counter()
    try:
        for sample in source:
            state = tracker.push(sample)
            if state is not None:
                status[state.status] = status.get(state.status, 0) + 1
                for f in state.flags:
                    flags[f] = flags.get(f, 0) + 1
    finally:
        wall = time.perf_counter() - t0
        tracker.close()
    H = tracker.diagnostics()
    r = pipeline_errors(H, truth, exo=method == "exoskeleton-angles")
    span = float(H[-1].t - H[0].t) if len(H) > 1 else 0.0

    def mm(key):
        return 1000 * rms(r.get(key, []))

    return {
        "source": source.info.name, "method": method, "truth": dict(getattr(truth, "meta", {}) or {}),
        "estimates": len(H), "estimates_with_pose": sum(h.T_arm_E is not None for h in H),
        "valid_fraction": r["valid_fraction"], "unmatched_estimates": r["unmatched"],
        "marker_rms_mm": {"m0": mm("e_m0"), "m1": mm("e_m1")},
        "arm_position_rms_mm": mm("e_pos"),
        "arm_orientation_rms_deg": float(np.degrees(rms(r.get("e_ori", [])))),
        "gh_rms_deg": r.get("gh_rms_deg", [float("nan")] * 3),
        "status": dict(sorted(status.items())), "flags": dict(sorted(flags.items())),
        "wall_s": wall, "x_realtime": span / wall if wall > 0 else float("nan"),
    }


def evaluate_recording(path, method: str = "default", truth_dir=None, calibration=None) -> dict:
    """``evaluate_source`` over the recording folder ``path`` (``ReplaySource``) against
    its optical truth (``path``/optical_truth/, or ``truth_dir``'s). calibration: as
    ``evaluate_source``, or "sim": ``calibrate`` for the truth's subject and seed (the
    calibration of the full evaluation; its report joins the result as "calibration")."""
    from tracking.sources.replay import ReplaySource
    from tracking.truth.optical import read_optical_truth

    source = ReplaySource(path)
    try:
        if source.info.robot_kind != "exoskeleton":
            raise ValueError(f"evaluate optical: {path} is a recording of an {source.info.robot_kind} device "
                             f"({source.info.name}); evaluate it with: evaluate inertial --source replay {path}")
        truth = read_optical_truth(truth_dir if truth_dir is not None else path)
        report = None
        if isinstance(calibration, str) and calibration == "sim":
            meta = truth.meta
            if "subject" not in meta or "seed" not in meta:
                raise ValueError(f"--calibration sim: the optical truth of {truth_dir or path} names no simulated "
                                 f"subject and seed (meta {sorted(meta)})")
            calibration, _, report = calibrate(meta["subject"], int(meta["seed"]), quick=False)
        out = evaluate_source(source, truth, method, calibration)
    finally:
        source.close()
    out["recording"] = str(path)
    if report is not None:
        out["calibration"] = report
    return out


def run(args: argparse.Namespace) -> int:
    if args.source is not None:
        from tracking.sources.select import parse_source_spec

        kind, path = parse_source_spec(args.source)
        if kind != "replay":
            raise ValueError(f"evaluate optical --source {kind}: only 'replay DIR' is supported (record a live "
                             f"session first: record --source lsl --out DIR, with the truth of publish --out)")
        summary = evaluate_recording(path, args.method, args.truth, args.calibration)
        text = M.to_json(summary)
        if args.json:
            Path(args.json).write_text(text)
        print(text)
        return 0
    summary = evaluate(Path(args.out), args.subject, args.seed, args.quick, log=lambda m: print(m, file=sys.stderr))
    text = M.to_json(summary)
    if args.json:
        Path(args.json).write_text(text)
    print(text)
    return 0

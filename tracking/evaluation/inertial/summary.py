"""Aggregation of the inertial evaluation: the paper's figures (Tables 1-3, Fig. 12's cycle
medians, sections 4.3.3-4.3.4) from the subjects' runs, as typed results.

Errors are pooled over all subjects' samples, split by the truth label of the cycle each
sample falls in (the transition is left out, as in the paper). Hybrid trackers count their
states with status OK; the conventional method counts every state. Figures are in cm and
deg, rounded as the tables print them; ``as_dict`` gives the JSON of ``--json`` and
summary.json.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Callable, Generic, TypeVar

import numpy as np

from tracking.evaluation import metrics as M
from tracking.evaluation.inertial.runs import SENSITIVITY, SubjectResult, VariantRun

LABELS = ("proper", "compensatory")
METHODS = ("default", "published", "conventional")

T = TypeVar("T")


@dataclass(frozen=True)
class PerLabel(Generic[T]):
    """One value per movement type (truth label)."""

    proper: T
    compensatory: T

    @classmethod
    def of(cls, value: Callable[[str], T]) -> "PerLabel[T]":
        return cls(value("proper"), value("compensatory"))

    def __getitem__(self, label: str) -> T:
        if label == "proper":
            return self.proper
        if label == "compensatory":
            return self.compensatory
        raise KeyError(f"movement label {label!r}: expected one of {LABELS}")


@dataclass(frozen=True)
class HybridVsConventional:
    """A median error of an inertial-robotic variant and of the conventional method."""

    hybrid: float
    conventional: float


@dataclass(frozen=True)
class VariantHeadline:
    """Tables 1-2 (cm, deg) and the heading-offset error (deg) of one hybrid variant."""

    shoulder_error_cm: PerLabel[HybridVsConventional]
    elbow_error_deg: PerLabel[HybridVsConventional]
    heading_error_deg: PerLabel[float]


Confusion = PerLabel[PerLabel[int]]  # cycles per truth label, then per verdict


@dataclass(frozen=True)
class Headline:
    """The headline figures (``--json``): the default tracker's Tables 1-2 and heading error,
    the published variant's, Table 3 summed over subjects, the latest convergence (s of
    motion) and the number of judged cycles."""

    shoulder_error_cm: PerLabel[HybridVsConventional]
    elbow_error_deg: PerLabel[HybridVsConventional]
    heading_error_deg: PerLabel[float]
    published: VariantHeadline
    confusion: Confusion
    first_convergence_s: float
    cycles: int

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class LabelMedians:
    """Median errors of one method and movement type: shoulder cm, elbow deg, heading deg
    (None: the method estimates no heading)."""

    shoulder_cm: float
    elbow_deg: float
    heading_deg: float | None


@dataclass(frozen=True)
class SubjectFigures:
    """Table 3 of one subject (confusion of the default, published and conventional
    trackers; labelled cycles without a verdict), its convergence (s of motion before the
    first converged heading) and the medians per method and movement type."""

    confusion: Confusion
    unjudged: int
    confusion_published: Confusion
    unjudged_published: int
    confusion_conventional: Confusion
    convergence_s: float
    convergence_s_published: float
    medians: dict[str, PerLabel[LabelMedians]]

    def flat_medians(self) -> dict[str, float]:
        """The medians as "method.label.figure" columns (the per-subject table)."""
        out = {}
        for name, per in self.medians.items():
            for l in LABELS:
                m = per[l]
                out[f"{name}.{l}.shoulder_cm"] = m.shoulder_cm
                out[f"{name}.{l}.elbow_deg"] = m.elbow_deg
                if m.heading_deg is not None:
                    out[f"{name}.{l}.heading_deg"] = m.heading_deg
        return out

    def as_dict(self) -> dict:
        return {"confusion": asdict(self.confusion), "unjudged": self.unjudged,
                "confusion_published": asdict(self.confusion_published), "unjudged_published": self.unjudged_published,
                "confusion_conventional": asdict(self.confusion_conventional), "convergence_s": self.convergence_s,
                "convergence_s_published": self.convergence_s_published} | self.flat_medians()


@dataclass(frozen=True)
class Percentiles:
    """95th percentiles of one method and movement type (cm, deg; heading None without one)."""

    shoulder_p95_cm: float
    elbow_p95_deg: float
    heading_p95_deg: float | None


@dataclass(frozen=True)
class Stability:
    """Section 4.3.4 for one subject, over the hybrid's proper and compensatory cycle
    medians: linear trend of the shoulder error (cm/min), share of cycles below 5 cm, share
    of cycles with a heading error below 5 deg, 95th percentile of the cycle medians (cm).
    None where there are too few cycles."""

    trend_cm_per_min: float | None
    cycles_below_5cm: float | None
    cycles_heading_below_5deg: float | None
    cycle_median_p95_cm: float | None


@dataclass(frozen=True)
class SensitivityChange:
    """Section 4.3.3: change of one variant's median and 95th-percentile errors against the
    default tracker, mean over subjects (cm, deg); what: the changed parameter."""

    median_shoulder_cm: float
    p95_shoulder_cm: float
    median_elbow_deg: float
    p95_elbow_deg: float
    median_displacement_cm: float
    p95_displacement_cm: float
    what: str


@dataclass(frozen=True)
class Details:
    """Everything else of summary.json: the displacement error (the paper's definition) per
    method, per-subject figures, unjudged cycles, the published variant's convergence,
    percentiles, stability, sensitivity and seconds per variant and subject."""

    displacement_error_cm: dict[str, PerLabel[float]]
    per_subject: dict[str, SubjectFigures]
    unjudged_cycles: int
    first_convergence_s_published: float
    percentiles: dict[str, PerLabel[Percentiles]]
    stability: dict[str, Stability]
    sensitivity: dict[str, SensitivityChange]
    speed: dict[str, dict[str, float]]

    def as_dict(self) -> dict:
        each = lambda d: {k: asdict(v) for k, v in d.items()}
        return {"displacement_error_cm": each(self.displacement_error_cm),
                "per_subject": {s: f.as_dict() for s, f in self.per_subject.items()},
                "unjudged_cycles": self.unjudged_cycles,
                "first_convergence_s_published": self.first_convergence_s_published,
                "percentiles": each(self.percentiles), "stability": each(self.stability),
                "sensitivity": each(self.sensitivity), "speed": self.speed}


@dataclass(frozen=True)
class Summary:
    headline: Headline
    details: Details

    def as_dict(self) -> dict:
        return {"headline": self.headline.as_dict(), "details": self.details.as_dict()}


@dataclass(frozen=True)
class Pooled:
    """Errors of one variant pooled over subjects, per movement type: shoulder and
    displacement (m), elbow and heading (rad; heading empty without one)."""

    shoulder: PerLabel[np.ndarray]
    elbow: PerLabel[np.ndarray]
    heading: PerLabel[np.ndarray]
    displacement: PerLabel[np.ndarray]


def _used(v: VariantRun, hybrid: bool) -> np.ndarray:
    """The states that count: status OK for a hybrid tracker, every estimate otherwise."""
    return v.ok if hybrid else np.isfinite(v.shoulder_err)


def _pool(results: list[SubjectResult], variant: str, hybrid: bool) -> Pooled:
    parts: dict[str, dict[str, list]] = {k: {l: [] for l in LABELS} for k in ("sh", "el", "hd", "dp")}
    for r in results:
        v = r.variants[variant]
        lab = M.labels_at(v.t, r.cycles)
        use = _used(v, hybrid)
        for l in LABELS:
            m = use & (lab == l)
            parts["sh"][l].append(v.shoulder_err[m])
            parts["el"][l].append(v.elbow_err[m])
            parts["dp"][l].append(v.displacement_err[m])
            if v.heading is not None:
                parts["hd"][l].append(v.heading.error[m])
    cat = lambda d: PerLabel.of(lambda l: np.concatenate(d[l]) if d[l] else np.zeros(0))
    return Pooled(cat(parts["sh"]), cat(parts["el"]), cat(parts["hd"]), cat(parts["dp"]))


def _confusion(r: SubjectResult, variant: str) -> tuple[Confusion, int]:
    """Confusion of one subject and the labelled cycles without a verdict (unjudged)."""
    truth = [c for c in r.cycles if c.label in LABELS]
    judged = r.variants[variant].verdicts
    pairs = M.match_cycles(judged, truth)
    conf = M.confusion((truth[i].label, judged[k].verdict) for i, k in pairs)
    n_judged = sum(sum(row.values()) for row in conf.values())
    return PerLabel.of(lambda a: PerLabel.of(lambda b: conf[a][b])), len(truth) - n_judged


def _median_cm(x) -> float:
    return M.cm(M.nanmedian(x))


def _median_deg(x) -> float:
    return M.deg(M.nanmedian(x))


def _variant_headline(hyb: Pooled, con: Pooled) -> VariantHeadline:
    both = lambda errors, f: PerLabel.of(lambda l: HybridVsConventional(f(errors(hyb)[l]), f(errors(con)[l])))
    return VariantHeadline(both(lambda p: p.shoulder, _median_cm), both(lambda p: p.elbow, _median_deg),
                           PerLabel.of(lambda l: _median_deg(hyb.heading[l])))


def summarise(results: list[SubjectResult]) -> Summary:
    """All figures of the evaluation."""
    pooled = {"default": _pool(results, "default", True), "published": _pool(results, "published", True),
              "conventional": _pool(results, "conventional", False)}
    per_subject = {}
    unjudged = 0
    for r in results:
        per_subject[r.subject] = _subject_figures(r)
        unjudged += per_subject[r.subject].unjudged
    total = PerLabel.of(lambda a: PerLabel.of(lambda b: sum(f.confusion[a][b] for f in per_subject.values())))
    convergence = lambda variant: [r.variants[variant].heading.t_converged - r.motion_start for r in results]
    default = _variant_headline(pooled["default"], pooled["conventional"])
    headline = Headline(
        shoulder_error_cm=default.shoulder_error_cm, elbow_error_deg=default.elbow_error_deg,
        heading_error_deg=default.heading_error_deg,
        published=_variant_headline(pooled["published"], pooled["conventional"]),
        confusion=total, first_convergence_s=round(M.nanmax(convergence("default")), 2),
        cycles=int(sum(total[a][b] for a in LABELS for b in LABELS)))
    percentile = lambda x, to: to(M.nanpercentile(x, 95))
    details = Details(
        # the paper's definition (section 4.3.3): error of the displacement from each one's own
        # nominal position, which a wrong upper-arm length shifts only indirectly
        displacement_error_cm={name: PerLabel.of(lambda l: _median_cm(p.displacement[l])) for name, p in pooled.items()},
        per_subject=per_subject,
        unjudged_cycles=unjudged,
        first_convergence_s_published=round(M.nanmax(convergence("published")), 2),
        percentiles={name: PerLabel.of(lambda l: Percentiles(
            percentile(p.shoulder[l], M.cm), percentile(p.elbow[l], M.deg),
            percentile(p.heading[l], M.deg) if len(p.heading[l]) else None)) for name, p in pooled.items()},
        stability={r.subject: _stability(r) for r in results},
        sensitivity=_sensitivity(results),
        speed={r.subject: {k: round(v.t_run, 2) for k, v in r.variants.items()} | {"simulate": round(r.t_open, 2)}
               for r in results})
    return Summary(headline, details)


def _subject_figures(r: SubjectResult) -> SubjectFigures:
    conf, unjudged = _confusion(r, "default")
    conf_p, unjudged_p = _confusion(r, "published")
    conf_c, _ = _confusion(r, "conventional")
    medians = {}
    for name in METHODS:
        v = r.variants[name]
        lab = M.labels_at(v.t, r.cycles)
        use = _used(v, name != "conventional")
        medians[name] = PerLabel.of(lambda l: LabelMedians(
            _median_cm(v.shoulder_err[use & (lab == l)]), _median_deg(v.elbow_err[use & (lab == l)]),
            _median_deg(v.heading.error[use & (lab == l)]) if v.heading is not None else None))
    conv = lambda variant: round(r.variants[variant].heading.t_converged - r.motion_start, 2)
    return SubjectFigures(conf, unjudged, conf_p, unjudged_p, conf_c, conv("default"), conv("published"), medians)


@dataclass(frozen=True)
class CycleMedians:
    """Fig. 12: one truth cycle of one subject and the medians of its samples (cm, deg,
    rounded; NaN without a value): shoulder errors of the default (hybrid), published and
    conventional trackers, the default's estimated and true heading offsets and absolute
    heading error, the published variant's heading error."""

    subject: str
    cycle: int
    t_start: float
    t_end: float
    label: str
    hybrid_shoulder_cm: float
    published_shoulder_cm: float
    conventional_shoulder_cm: float
    heading_est_deg: float
    heading_true_deg: float
    heading_abs_err_deg: float
    published_heading_abs_err_deg: float

    def csv_row(self) -> list:
        """The row of cycles.csv (an empty cell where there is no value)."""
        values = (getattr(self, f.name) for f in fields(self))
        return [v if not isinstance(v, float) or math.isfinite(v) else "" for v in values]


CYCLE_COLUMNS = tuple(f.name for f in fields(CycleMedians))


def cycle_medians(r: SubjectResult) -> list[CycleMedians]:
    """Per truth cycle of one subject: its label and the cycle medians of Fig. 12."""
    d, c, p = r.variants["default"], r.variants["conventional"], r.variants["published"]
    cyc = r.cycles
    cols = [
        M.per_cycle_medians(d.t, np.where(d.ok, d.shoulder_err, np.nan), cyc) * 100,
        M.per_cycle_medians(p.t, np.where(p.ok, p.shoulder_err, np.nan), cyc) * 100,
        M.per_cycle_medians(c.t, c.shoulder_err, cyc) * 100,
        np.degrees(M.per_cycle_medians(d.t, M.unwrap_finite(d.heading.estimate), cyc)),
        np.degrees(M.per_cycle_medians(d.t, np.unwrap(d.heading.true), cyc)),
        np.degrees(M.per_cycle_medians(d.t, np.where(d.ok, d.heading.error, np.nan), cyc)),
        np.degrees(M.per_cycle_medians(p.t, np.where(p.ok, p.heading.error, np.nan), cyc)),
    ]
    return [CycleMedians(r.subject, cy.index, round(cy.t_start, 2), round(cy.t_end, 2), cy.label,
                         *(round(float(v[k]), 3) if math.isfinite(v[k]) else float("nan") for v in cols))
            for k, cy in enumerate(cyc)]


def _stability(r: SubjectResult) -> Stability:
    rows = [x for x in cycle_medians(r) if x.label != "transition"]
    t = np.array([x.t_start for x in rows if math.isfinite(x.hybrid_shoulder_cm)])
    e = np.array([x.hybrid_shoulder_cm for x in rows if math.isfinite(x.hybrid_shoulder_cm)], dtype=float)
    h = np.array([x.heading_abs_err_deg for x in rows if math.isfinite(x.heading_abs_err_deg)], dtype=float)
    return Stability(
        trend_cm_per_min=round(float(np.polyfit(t / 60, e, 1)[0]), 3) if len(t) > 2 else None,
        cycles_below_5cm=round(float(np.mean(e < 5.0)), 3) if len(e) else None,
        cycles_heading_below_5deg=round(float(np.mean(h < 5.0)), 3) if len(h) else None,
        cycle_median_p95_cm=round(float(np.percentile(e, 95)), 2) if len(e) else None)


def _sensitivity(results: list[SubjectResult]) -> dict[str, SensitivityChange]:
    """Section 4.3.3: change of the median and 95th-percentile errors against the default
    tracker, averaged over subjects (cm, deg), both movement types pooled."""
    out = {}
    for name in SENSITIVITY:
        if name not in results[0].variants:
            continue
        ch = {f.name: [] for f in fields(SensitivityChange) if f.name != "what"}
        for r in results:
            base, var = r.variants["default"], r.variants[name]
            mb = base.ok & np.isin(M.labels_at(base.t, r.cycles), LABELS)
            mv = var.ok & np.isin(M.labels_at(var.t, r.cycles), LABELS)
            for key, b, v, scale in (("shoulder_cm", base.shoulder_err, var.shoulder_err, 100.0),
                                     ("elbow_deg", base.elbow_err, var.elbow_err, 180 / math.pi),
                                     ("displacement_cm", base.displacement_err, var.displacement_err, 100.0)):
                ch["median_" + key].append((M.nanmedian(v[mv]) - M.nanmedian(b[mb])) * scale)
                ch["p95_" + key].append((M.nanpercentile(v[mv], 95) - M.nanpercentile(b[mb], 95)) * scale)
        out[name] = SensitivityChange(**{k: round(float(np.mean(v)), 3) for k, v in ch.items()}, what=SENSITIVITY[name])
    return out

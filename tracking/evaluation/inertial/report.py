"""The inertial evaluation's tables (tables.md and the CSV files of the same rows) and the
whole output folder (``write_outputs``)."""
from __future__ import annotations

from pathlib import Path

from tracking import reasons
from tracking.evaluation import metrics as M
from tracking.evaluation import reference as ref
from tracking.evaluation.inertial.runs import SubjectResult
from tracking.evaluation.inertial.summary import (CYCLE_COLUMNS, LABELS, HybridVsConventional, PerLabel, Summary,
                                                  cycle_medians)
from tracking.evaluation.tables import Table

def error_tables(summary: Summary) -> list[tuple[str, str, Table, str]]:
    """Tables 1 and 2 as (title, unit, table, csv file): the medians of the conventional
    method and the two hybrid variants beside the paper's."""
    h = summary.headline
    return [("Table 1: shoulder position error", "cm",
             _error_table("cm", h.shoulder_error_cm, h.published.shoulder_error_cm, ref.INERTIAL_SHOULDER_ERROR_CM),
             "table1.csv"),
            ("Table 2: elbow-angle error", "deg",
             _error_table("deg", h.elbow_error_deg, h.published.elbow_error_deg, ref.INERTIAL_ELBOW_ERROR_DEG),
             "table2.csv")]


def _error_table(unit: str, default: PerLabel[HybridVsConventional], published: PerLabel[HybridVsConventional],
                 paper: dict[str, ref.PaperMedians]) -> Table:
    rows = []
    for l in LABELS:
        rows.append([l, "conventional", default[l].conventional, paper[l].conventional])
        rows.append([l, "hybrid (default)", default[l].hybrid, paper[l].hybrid])
        rows.append([l, "hybrid (published)", published[l].hybrid, paper[l].hybrid])
    return Table(["movement", "method", f"median {unit}", f"paper {unit}"], rows)


def displacement_table(summary: Summary) -> Table:
    d = summary.details.displacement_error_cm
    paper = ref.INERTIAL_SHOULDER_ERROR_CM
    rows = [[l] + [d[name][l] for name in ("conventional", "default", "published")]
            + [paper[l].conventional, paper[l].hybrid] for l in LABELS]
    return Table(["movement", "conventional", "hybrid (default)", "hybrid (published)", "paper conv.", "paper hyb."],
                 rows)


def heading_table(summary: Summary) -> Table:
    h = summary.headline
    rows = [[l, h.heading_error_deg[l], h.published.heading_error_deg[l], ref.INERTIAL_HEADING_ERROR_DEG[l]]
            for l in LABELS]
    return Table(["movement", "default", "published", "paper"], rows)


def confusion_table(summary: Summary) -> Table:
    """Table 3: the default tracker's confusion per subject."""
    rows = []
    for s, f in summary.details.per_subject.items():
        c = f.confusion
        rows.append([s, "proper", c.proper.proper, c.proper.compensatory, f.unjudged])
        rows.append([s, "compensatory", c.compensatory.proper, c.compensatory.compensatory, ""])
    return Table(["subject", "actual", "predicted proper", "predicted compensatory", "unjudged"], rows)


def other_confusion_table(summary: Summary) -> Table:
    """Table 3's rule on the published variant and on the conventional method."""
    rows = []
    for s, f in summary.details.per_subject.items():
        for name, c in (("published", f.confusion_published), ("conventional", f.confusion_conventional)):
            rows.append([s, name, c.proper.proper, c.proper.compensatory, c.compensatory.proper,
                         c.compensatory.compensatory])
    return Table(["subject", "method", "prop->prop", "prop->comp", "comp->prop", "comp->comp"], rows)


def convergence_table(summary: Summary) -> Table:
    rows = [[s, f.convergence_s, f.convergence_s_published] for s, f in summary.details.per_subject.items()]
    return Table(["subject", "default", "published"], rows)


def per_subject_table(summary: Summary) -> Table:
    per = summary.details.per_subject
    keys = list(next(iter(per.values())).flat_medians())
    rows = [[s] + [f.flat_medians()[k] for k in keys] for s, f in per.items()]
    return Table(["subject"] + keys, rows)


def sensitivity_table(summary: Summary) -> Table:
    rows = [[k, v.what, v.median_shoulder_cm, v.p95_shoulder_cm, v.median_displacement_cm, v.p95_displacement_cm,
             v.median_elbow_deg, v.p95_elbow_deg] for k, v in summary.details.sensitivity.items()]
    return Table(["variant", "what", "d median shoulder cm", "d p95 shoulder cm", "d median displ. cm",
                  "d p95 displ. cm", "d median elbow deg", "d p95 elbow deg"], rows)


def stability_table(summary: Summary) -> Table:
    rows = [[s, v.trend_cm_per_min, v.cycles_below_5cm, v.cycle_median_p95_cm, v.cycles_heading_below_5deg]
            for s, v in summary.details.stability.items()]
    return Table(["subject", "trend cm/min", "share of cycles < 5 cm", "p95 of cycle medians cm",
                  "share of cycles heading < 5 deg"], rows)


def percentile_table(summary: Summary) -> Table:
    rows = [[name, l, v[l].shoulder_p95_cm, v[l].elbow_p95_deg, v[l].heading_p95_deg]
            for name, v in summary.details.percentiles.items() for l in LABELS]
    return Table(["method", "movement", "shoulder p95 cm", "elbow p95 deg", "heading p95 deg"], rows)


def unjudged_reasons(results: list[SubjectResult], variant: str = "default") -> str:
    """Why the variant left labelled cycles without a verdict, as "N why, ...": the first
    reason code of each unjudged verdict matched to a labelled truth cycle, and "no verdict"
    for a labelled cycle no verdict covers (the counts add up to ``_confusion``'s unjudged)."""
    from collections import Counter

    from tracking.compensation import UNJUDGED

    names = {reasons.UNUSABLE: "too little usable estimate (e.g. before the first heading estimate)",
             reasons.OUTSIDE_STRETCH_CUT: "a stretch outside cut by a loss of the estimate",
             reasons.NEAR_TOLERANCE_SHARE: "too close to the tolerance for the estimate's uncertainty",
             reasons.NEAR_TOLERANCE_STRETCH: "too close to the tolerance for the estimate's uncertainty"}
    n: Counter = Counter()
    for r in results:
        truth = [c for c in r.cycles if c.label in LABELS]
        verdicts = r.variants[variant].verdicts
        pairs = M.match_cycles(verdicts, truth)
        n["no verdict"] += len(truth) - len(pairs)
        n.update(names.get(verdicts[k].reasons[0].code, verdicts[k].reasons[0].code)
                 for _, k in pairs if verdicts[k].verdict == UNJUDGED and verdicts[k].reasons)
    return ", ".join(f"{k} {why}" for why, k in n.most_common() if k) or "none"


def markdown(results: list[SubjectResult], summary: Summary) -> str:
    """tables.md: every table with its title and notes."""
    md = ["# Inertial-robotic tracking on the virtual patient (paper profile)\n",
          f"Subjects: {', '.join(r.subject for r in results)}; samples with status OK for the hybrid "
          "trackers, all samples for the conventional method; medians over all subjects' samples.\n"]
    for title, unit, table, _ in error_tables(summary):
        md.append(f"## {title} (median, {unit})\n")
        md.append(table.markdown())
    md.append("## Table 1 with the paper's error definition: shoulder displacement error (median, cm)\n")
    md.append("Each method's displacement from its own nominal position against the true one's (the "
              "hybrid's nominal: its median over the first 30 s of converged states); unlike the absolute "
              "error above, the tape error of the upper-arm length cancels mostly.\n\n")
    md.append(displacement_table(summary).markdown())
    md.append("## Heading-offset error (median absolute, deg)\n")
    md.append(heading_table(summary).markdown())
    md.append("## Table 3: compensation detection, confusion per subject (default tracker)\n")
    md.append(confusion_table(summary).markdown())
    md.append(f"\nCycles judged: {summary.headline.cycles}; labelled cycles without a verdict: "
              f"{summary.details.unjudged_cycles} ({unjudged_reasons(results)}).\n")
    md.append("\nThe same rule on the published variant and on the conventional method:\n\n")
    md.append(other_confusion_table(summary).markdown())
    md.append("\n## Convergence (s of motion before the first converged heading)\n")
    md.append(convergence_table(summary).markdown())
    md.append("\n## Per subject (medians; cm, deg)\n")
    md.append(per_subject_table(summary).markdown())
    md.append("\n## Section 4.3.3: sensitivity (default tracker; change against the nominal parameters, "
              "mean over subjects)\n")
    md.append(sensitivity_table(summary).markdown())
    md.append("\n'shoulder': the absolute position error, which a wrong upper-arm length shifts directly; "
              "'displ.': the paper's definition, the error of the displacement from each one's own nominal "
              "position (the estimate's: its median over the first 30 s of converged states).\n")
    md.append("\n## Section 4.3.4: long-time stability (hybrid, cycle medians, proper and compensatory)\n")
    md.append(stability_table(summary).markdown())
    md.append("\n## Percentiles (95th)\n")
    md.append(percentile_table(summary).markdown())
    return "\n".join(md)


def write_csvs(out: Path, results: list[SubjectResult], summary: Summary) -> None:
    """The tables as CSV files (machine-readable column names) and cycles.csv (Fig. 12's
    cycle medians of every subject)."""
    for _, _, table, name in error_tables(summary):
        table.write_csv(out / name, ["movement", "method", "median", "paper"])
    heading_table(summary).write_csv(out / "heading.csv")
    confusion_table(summary).write_csv(out / "table3.csv", ["subject", "actual", "predicted_proper",
                                                            "predicted_compensatory", "unjudged"])
    per_subject_table(summary).write_csv(out / "per_subject.csv")
    sensitivity_table(summary).write_csv(out / "sensitivity.csv", [
        "variant", "what", "d_median_shoulder_cm", "d_p95_shoulder_cm", "d_median_displacement_cm",
        "d_p95_displacement_cm", "d_median_elbow_deg", "d_p95_elbow_deg"])
    rows = [c.csv_row() for r in results for c in cycle_medians(r)]
    if rows:
        Table(CYCLE_COLUMNS, rows).write_csv(out / "cycles.csv")


def write_outputs(out: Path, results: list[SubjectResult], summary: Summary) -> None:
    """Everything of ``evaluate inertial --out DIR``: tables.md, the CSV files, fig12.png,
    heading.png, summary.json."""
    from tracking.evaluation.inertial.figures import write_figures

    out.mkdir(parents=True, exist_ok=True)
    (out / "tables.md").write_text(markdown(results, summary))
    write_csvs(out, results, summary)
    write_figures(out, results)
    (out / "summary.json").write_text(M.to_json(summary.as_dict()) + "\n")

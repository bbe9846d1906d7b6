"""A patient's progress report: one PDF with a summary page per session and a progress
page, and the progress figure as PNG, in the patient's folder.

    python main.py report --patient NAME [--data-dir D]

writes ``<data dir>/patients/<safe name>/report/progress_report.pdf`` and
``progress.png``. The sessions are the patient's history entries (``game.history``)
whose folders still hold a session.json, oldest first. The progress page plots the
length-independent metrics of ``game.history.session_metrics`` per session, over the
sessions' dates: share of proper cycles, median shoulder displacement (with the
tolerance in force at each session), share of time outside (with the allowed share),
path accuracy, smoothness and pace; a dotted vertical line marks a session whose
thresholds differ from the one before, labelled with the new values.
"""
from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from game.history import locate_session, session_metrics  # noqa: E402
from game.i18n import N_, _, number  # noqa: E402
from game.session import CSV_NAME, read_session, read_tracking_csv  # noqa: E402
from game.settings import SettingsStore  # noqa: E402

PDF_NAME = "progress_report.pdf"
PNG_NAME = "progress.png"

# metric -> (panel title, factor to the plotted unit, unit, threshold field drawn beside it or
# None); titles and labels are translated where drawn (game.i18n)
PANELS: dict[str, tuple[str, float, str, str | None]] = {
    "proper_share": (N_("Proper cycles"), 100.0, "%", None),
    "median_displacement_m": (N_("Shoulder displacement\n(median of the cycles' maxima)"), 100.0, "cm",
                              "tolerance_m"),
    "time_outside_share": (N_("Time outside the tolerance"), 100.0, "%", "fraction_outside"),
    "accuracy": (N_("Path accuracy"), 100.0, "%", None),
    "smoothness": (N_("Smoothness"), 100.0, "%", None),
    "pace": (N_("Pace"), 100.0, "%", None),
}
THRESHOLD_LABELS = {"tolerance_m": N_("tolerance in force"), "fraction_outside": N_("allowed share outside")}


@dataclass(frozen=True)
class SessionRecord:
    """One kept session: its folder, session.json content and comparable metrics."""

    folder: Path
    data: dict
    metrics: dict

    @property
    def created(self) -> dt.datetime:
        return dt.datetime.fromisoformat(self.data["created"])


def patient_sessions(store: SettingsStore, patient: str) -> tuple[list[SessionRecord], list[str]]:
    """(the patient's sessions that can still be read, oldest first; the history entries
    that could not, each as "<created>: <why>")."""
    records, missing = [], []
    for entry in store.history(patient):
        folder = locate_session(entry, store.data_dir)
        if folder is None:
            missing.append(f"{entry.get('created', '?')}: session folder {entry.get('folder')!r} is gone")
            continue
        data = read_session(folder)
        records.append(SessionRecord(folder, data, session_metrics(data)))
    records.sort(key=lambda r: r.created)
    return records, missing


def date_label(created: dt.datetime) -> str:
    """Tick label of a session: date over local time of day."""
    local = created.astimezone() if created.tzinfo else created
    return local.strftime("%Y-%m-%d\n%H:%M")


def value_text(value: float, unit: str) -> str:
    """A plotted value as written beside its point: % whole, cm to a millimetre."""
    return number(value, 0) if unit == "%" else number(value, 1)


def _threshold_changes(records: list[SessionRecord]) -> list[tuple[int, str]]:
    """(index, label) of every session whose thresholds differ from the one before."""
    out = []
    for i in range(1, len(records)):
        a, b = records[i - 1].metrics, records[i].metrics
        parts = []
        if a["tolerance_m"] != b["tolerance_m"]:
            parts.append(_("tolerance {value} cm").format(value=number(100 * b["tolerance_m"], 0)))
        if a["fraction_outside"] != b["fraction_outside"]:
            parts.append(_("allowed {value} %").format(value=number(100 * b["fraction_outside"], 0)))
        if a["time_outside_s"] != b["time_outside_s"]:
            parts.append(_("allowed {value} s (reach)").format(value=number(b["time_outside_s"], 1)))
        if parts:
            out.append((i, ", ".join(parts)))
    return out


def progress_figure(records: list[SessionRecord], patient: str):
    """The progress page (A4 portrait): six panels, one metric each, over the sessions."""
    fig, axes = plt.subplots(3, 2, figsize=(8.27, 11.69), dpi=100)
    fig.suptitle(_("Progress over sessions - {name}").format(name=patient), fontsize=16, weight="bold", x=0.05, ha="left", y=0.985)
    first, last = records[0].created, records[-1].created
    fig.text(0.05, 0.955, _("{n} sessions from {first} to {last}. Every value is a share, median or mean per judged "
                            "cycle,\nso sessions of different length compare. Red dashes: the threshold in force at "
                            "each session.").format(n=len(records), first=f"{first:%Y-%m-%d}",
                                                    last=f"{last:%Y-%m-%d}"), fontsize=9, va="top")
    x = list(range(len(records)))
    labels = [date_label(r.created) for r in records]
    changes = _threshold_changes(records)
    for ax, (key, (title, factor, unit, threshold)) in zip(axes.flat, PANELS.items()):
        y = [None if r.metrics[key] is None else factor * r.metrics[key] for r in records]
        shown = [(xi, yi) for xi, yi in zip(x, y) if yi is not None]
        if shown:
            ax.plot([p[0] for p in shown], [p[1] for p in shown], "-o", color="#1f4fbf", lw=2, ms=7,
                    label=_("session"))
            for xi, yi in shown:
                ax.annotate(value_text(yi, unit), (xi, yi), textcoords="offset points", xytext=(0, 8), ha="center",
                            fontsize=10)
        if threshold is not None:
            ty = [factor * r.metrics[threshold] for r in records]
            ax.hlines(ty, [xi - 0.3 for xi in x], [xi + 0.3 for xi in x], colors="#c00000", linestyles="--", lw=2,
                      label=_(THRESHOLD_LABELS[threshold]))
            ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=9, frameon=False, ncol=2,
                      borderaxespad=0.2)
        top = max([v for v in y if v is not None] + ([factor * r.metrics[threshold] for r in records]
                                                     if threshold else []) + [1e-9])
        ax.set_ylim(0, 110 if unit == "%" and top <= 100 else 1.25 * top)
        for i, text in changes:
            ax.axvline(i - 0.5, color="#555555", ls=":", lw=1.2)
        ax.set_title(_(title), fontsize=11, loc="left", pad=20 if threshold else 6)
        ax.set_ylabel(_(unit))
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_xlim(-0.5, len(records) - 0.5)
        ax.grid(axis="y", color="#dddddd")
        if not shown:
            ax.text(0.5, 0.5, _("no judged cycles"), ha="center", va="center", transform=ax.transAxes)
    if changes:
        fig.text(0.05, 0.015, _("Dotted lines: thresholds changed - {changes}").format(changes="; ".join(
            _("from {date}: {change}").format(date=labels[i].replace(chr(10), " "), change=text)
            for i, text in changes)), fontsize=8.5, wrap=True)
    fig.tight_layout(rect=(0.0, 0.03, 1.0, 0.94))
    return fig


def build_patient_report(store: SettingsStore, patient: str,
                         each: Callable[[Iterable], Iterable] = lambda it: it) -> tuple[Path, list[str]]:
    """Write the patient's progress report (PDF: a summary page per session, then the
    progress page) and ``progress.png`` into ``<patient folder>/report/``; returns (the
    PDF's path, the history entries left out). each: wraps the loop over the sessions
    (a progress bar). Raises FileNotFoundError when the patient has no readable session."""
    from game.report import save_figure, summary_page, write_pdf

    records, missing = patient_sessions(store, patient)
    if not records:
        raise FileNotFoundError(f"{store.history_path(patient)}: no kept session of patient {patient!r}"
                                + (f" ({len(missing)} history entries whose folders are gone)" if missing else ""))
    out = store.patient_dir(patient) / "report"

    def pages():
        for r in each(records):
            yield summary_page(r.data, read_tracking_csv(r.folder / CSV_NAME))
        fig = progress_figure(records, patient)
        save_figure(fig, out / PNG_NAME, close=False)
        yield fig

    pdf_path = write_pdf(out / PDF_NAME, pages(), title=_("Progress report - {name}").format(name=patient))
    return pdf_path, missing


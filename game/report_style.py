"""How the report's plots tell the verdicts and truth labels apart: colours, markers,
hatching and words (shared by ``game.report`` and ``game.report_scores``)."""
from __future__ import annotations

from game.i18n import N_

VERDICT_COLOURS = {"proper": "#28a745", "compensatory": "#ff8c00", "unjudged": "#9e9e9e", None: "#888888"}
TRUTH_COLOURS = {"proper": "#28a745", "compensatory": "#ff8c00", "transition": "#6f42c1"}
# what each verdict looks like besides its colour: marker (top view), hatching (shading, bars)
VERDICT_MARKERS = {"proper": "o", "compensatory": "x", "unjudged": "s", None: "."}
VERDICT_HATCH = {"proper": "", "compensatory": "///", "unjudged": "..", None: ""}
VERDICT_WORDS = {"proper": N_("proper"), "compensatory": N_("compensatory"), "unjudged": N_("not judged")}
TRUTH_WORDS = {"proper": N_("proper"), "compensatory": N_("compensatory"), "transition": N_("transition")}
VERDICTS = ("proper", "compensatory", "unjudged")
LEGEND_PT = 10  # legend text, pt: readable on paper and on screen

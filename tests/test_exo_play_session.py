"""A whole headless game session with the exoskeleton patient (slow: ~1 min of rendering):

    python main.py play --headless --device exoskeleton --exercise rectangle --profile demo ...

Proper cycles are judged proper against the truth labels and the shoulder of the
optical tracker is within millimetres of the truth where both markers are seen. The
compensating shoulder takes m0 out of r0's view and m1 is hidden by the forearm and the
exoskeleton bar (docs/optical.md): the tracker then has no shoulder estimate and says so,
and those cycles are reported unjudged with the reason, never called proper.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import without_report

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    import argparse

    from game import cli_play

    out = tmp_path_factory.mktemp("exo_demo")
    p = argparse.ArgumentParser()
    cli_play.add_arguments(p)
    args = p.parse_args(["--headless", "--device", "exoskeleton", "--exercise", "rectangle", "--profile", "demo",
                         "--subject", "S1", "--out", str(out), "--no-3d", "--screenshot-every", "1000"])
    with without_report():  # no test here looks at the report
        assert cli_play.run(args) == 0
    from game.session import read_tracking_csv

    return json.loads((out / "session.json").read_text()), read_tracking_csv(out / "tracking.csv")


def test_whole_exoskeleton_session_judges_proper_cycles(session):
    data, cols = session
    assert data["source"]["info"]["robot_kind"] == "exoskeleton" and data["source"]["device"] == "exoskeleton"
    cycles = data["cycles"]
    labels = [c["truth_label"] for c in cycles]
    assert labels.count("proper") >= 8 and labels.count("compensatory") >= 6  # truth labels recorded
    assert all(c["verdict"] == "proper" for c in cycles if c["truth_label"] == "proper")
    ok = cols["status"] == "ok"
    err = np.linalg.norm(np.column_stack([cols[f"shoulder_{a}"] - cols[f"truth_shoulder_{a}"] for a in "xyz"]), axis=1)
    assert ok.sum() > 1000 and np.nanmedian(err[ok]) < 0.004


def test_compensatory_cycles_are_never_called_proper(session):
    data, _ = session
    comp = [c for c in data["cycles"] if c["truth_label"] == "compensatory"]
    assert comp and all(c["verdict"] in ("compensatory", "unjudged") for c in comp)
    unjudged = [c for c in comp if c["verdict"] == "unjudged"]
    assert all("shoulder estimate available for only" in c["reason"] for c in unjudged)

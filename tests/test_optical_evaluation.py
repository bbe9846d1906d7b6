"""The `evaluate optical` command: arguments, and (slow) a quick run end to end."""
import argparse
import json

import pytest

from tracking.evaluation import metrics as M
from tracking.evaluation.optical import command
from tracking.evaluation.optical.study import evaluate


def test_arguments_of_evaluate_optical():
    p = argparse.ArgumentParser()
    command.add_arguments(p)
    a = p.parse_args(["--out", "x", "--json", "y.json", "--quick"])
    assert a.out == "x" and a.json == "y.json" and a.quick and a.subject == "S1"
    with pytest.raises(SystemExit):
        p.parse_args([])  # --out is required


@pytest.mark.slow
def test_quick_evaluation_writes_the_tables_figures_and_json(tmp_path):
    s = evaluate(tmp_path, quick=True, log=lambda m: None)
    for f in ("table5.md", "table6.md", "sensitivity.csv", "fig13_boxplots.png", "fig17_COMB.png", "results.json"):
        assert (tmp_path / f).exists(), f
    back = json.loads((tmp_path / "results.json").read_text())
    assert set(back["arm_orientation_rms_deg"]) == {"paper", "improved", "rgb_only", "exoskeleton"}
    assert back["arm_orientation_rms_deg"]["improved"] < back["arm_orientation_rms_deg"]["paper"]
    assert back["arm_orientation_rms_deg"]["improved"] < back["arm_orientation_rms_deg"]["exoskeleton"]
    assert back["calibration_gh_error_mm"] < 5.0
    assert s.marker_rms_mm.m0 < 1.0
    assert json.loads(M.to_json(s.as_dict())) == back  # results.json is the returned summary

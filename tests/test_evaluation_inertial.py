"""The inertial evaluation command on a short session: outputs and the JSON keys."""
import argparse
import json
import math

import numpy as np
import pytest

from tracking.evaluation import cli, metrics as M
from tracking.evaluation.inertial.report import write_outputs
from tracking.evaluation.inertial.runs import evaluate_subject
from tracking.evaluation.inertial.sessions import SessionSpec
from tracking.evaluation.inertial.summary import summarise


def test_metrics_on_analytic_cases():
    assert np.allclose(M.position_error(np.zeros((2, 3)), [[3, 4, 0], [0, 0, 1]]), [5, 1])
    assert M.angle_error(math.radians(179), math.radians(-179)) == pytest.approx(math.radians(2))
    assert M.nanmax([1.0, np.nan, 3.0]) == 3.0 and math.isnan(M.nanmax([np.nan]))

    class C:
        def __init__(self, a, b, label):
            self.t_start, self.t_end, self.label = a, b, label

    truth = [C(0, 5, "proper"), C(5, 10, "compensatory"), C(10, 15, "proper")]
    judged = [C(0.2, 5.1, "proper"), C(5.1, 9.0, "proper"), C(9.0, 14.9, "proper")]
    pairs = M.match_cycles(judged, truth)
    assert pairs == [(0, 0), (1, 1), (2, 2)]
    conf = M.confusion((truth[i].label, judged[k].label) for i, k in pairs)
    assert conf == {"proper": {"proper": 2, "compensatory": 0}, "compensatory": {"proper": 1, "compensatory": 0}}
    assert list(M.labels_at([1, 7, 20], truth)) == ["proper", "compensatory", ""]
    assert np.allclose(M.per_cycle_medians(np.array([1.0, 2.0, 6.0]), np.array([1.0, 3.0, 5.0]), truth)[:2], [2.0, 5.0])


@pytest.fixture(scope="module")
def short_result():
    return evaluate_subject(SessionSpec(subject="S3", seed=0, duration=70.0, sensitivity=False))


@pytest.mark.slow
def test_short_session_summary_has_the_issue_keys(short_result, tmp_path):
    summary = summarise([short_result])
    h = summary.headline.as_dict()
    assert set(h) == {"shoulder_error_cm", "elbow_error_deg", "heading_error_deg", "published", "confusion",
                      "first_convergence_s", "cycles"}
    for block in ("shoulder_error_cm", "elbow_error_deg"):
        assert set(h[block]) == {"proper", "compensatory"}
        assert set(h[block]["proper"]) == {"hybrid", "conventional"}
        assert set(h["published"][block]["compensatory"]) == {"hybrid", "conventional"}
    assert set(h["heading_error_deg"]) == {"proper", "compensatory"}
    assert set(h["published"]) == {"shoulder_error_cm", "elbow_error_deg", "heading_error_deg"}
    assert set(h["confusion"]) == {"proper", "compensatory"} and set(h["confusion"]["proper"]) == {"proper", "compensatory"}
    # the paper profile squeezed into 70 s: every judged cycle right
    c = h["confusion"]
    assert c["proper"]["proper"] + c["compensatory"]["compensatory"] == h["cycles"] >= 7
    assert c["proper"]["compensatory"] == c["compensatory"]["proper"] == 0
    assert h["shoulder_error_cm"]["proper"]["hybrid"] < 2.5
    assert h["first_convergence_s"] <= 30.0
    write_outputs(tmp_path, [short_result], summary)
    for name in ("tables.md", "table1.csv", "table2.csv", "table3.csv", "cycles.csv", "fig12.png", "heading.png",
                 "summary.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert "Table 1" in (tmp_path / "tables.md").read_text()
    json.loads((tmp_path / "summary.json").read_text())


def test_cli_dispatch_and_missing_files(tmp_path):
    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    args = p.parse_args(["broad", "nothing.hdf5", "--rotate-deg", "137"])
    assert args.rotate_deg == 137.0
    with pytest.raises(FileNotFoundError):
        cli.run(args)
    args = p.parse_args(["inertial", "--out", str(tmp_path), "--sensor-file", str(tmp_path / "none.toml")])
    with pytest.raises(FileNotFoundError, match="sensor file"):
        cli.run(args)
    with pytest.raises(ValueError, match="study"):
        cli.run(argparse.Namespace(study=None))


def test_to_json_is_strict_json_with_null_for_non_finite_and_numpy_values():
    import json

    from tracking.evaluation.metrics import to_json

    obj = {"a": np.float64("nan"), "b": [np.inf, -np.inf, np.float32(1.5)], "c": np.arange(3),
           "d": (np.int64(4), np.bool_(True)), 5: {"e": np.array([[np.nan, 2.0]])}, "f": None, "g": "x"}
    text = to_json(obj)
    assert "NaN" not in text and "Infinity" not in text
    back = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict token {c}"))
    assert back == {"a": None, "b": [None, None, 1.5], "c": [0, 1, 2], "d": [4, True], "5": {"e": [[None, 2.0]]},
                    "f": None, "g": "x"}
    with pytest.raises(TypeError, match="cannot write a object"):
        to_json({"x": object()})


def test_the_table_writer_gives_markdown_and_csv_of_the_same_rows(tmp_path):
    import csv

    from tracking.evaluation.tables import Table

    t = Table(["movement", "median cm"], [["proper", 1.37], ["compensatory", float("nan")]])
    assert t.markdown() == ("| movement | median cm |\n|---|---|\n| proper | 1.37 |\n"
                            "| compensatory | nan |\n")
    t.write_csv(tmp_path / "t.csv", ["movement", "median"])
    with open(tmp_path / "t.csv", newline="") as f:
        assert list(csv.reader(f)) == [["movement", "median"], ["proper", "1.37"], ["compensatory", "nan"]]


def test_per_label_values_are_read_by_label_and_reject_others():
    from tracking.evaluation.inertial.summary import PerLabel

    v = PerLabel.of(lambda l: len(l))
    assert (v["proper"], v["compensatory"]) == (6, 12)
    with pytest.raises(KeyError, match="transition"):
        v["transition"]

"""evaluate: a short human-readable summary of the study's figures; JSON only in --json FILE."""
import argparse
import json

from tracking.evaluation import cli


def test_summary_flattens_rounds_and_caps():
    lines = cli.summary_lines({"shoulder_error_cm": {"proper": {"hybrid": 1.3712, "conventional": 3.5}},
                               "cycles": 408, "method": "default", "ok": True, "series": [1, 2, 3],
                               "heading": {"proper": None}})
    assert [ln.split() for ln in lines] == [["shoulder_error_cm", "/", "proper", "/", "hybrid", "1.37"],
                                           ["shoulder_error_cm", "/", "proper", "/", "conventional", "3.5"],
                                           ["cycles", "408"], ["method", "default"], ["ok", "True"],
                                           ["series", "3", "values"], ["...", "1", "without", "a", "value"]]
    capped = cli.summary_lines({f"k{i}": float(i) for i in range(30)}, limit=5)
    assert len(capped) == 6 and capped[-1].strip() == "... 25 more figures"


def test_split_figures_takes_the_leading_json_object():
    assert cli.split_figures('{"a": 1}\nevaluate x: done\n') == ({"a": 1}, "\nevaluate x: done\n")
    assert cli.split_figures("no json here") == (None, "no json here")
    assert cli.split_figures("[1, 2]") == (None, "[1, 2]")


def study(args):
    figures = {"heading_error_deg": {"median": 0.7571}, "windows": 2}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh)
    print(json.dumps(figures))
    print("study: 2 windows in 1 s")
    return 0


def test_evaluate_prints_the_summary_not_the_json(tmp_path, capsys):
    out = tmp_path / "f.json"
    args = argparse.Namespace(study="broad", _study=study, _study_module="x", json=str(out))
    assert cli.run(args) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[0] == "evaluate broad:"
    assert "heading_error_deg / median  0.757" in printed and "{" not in printed
    assert printed.strip().endswith("study: 2 windows in 1 s") and str(out) in printed
    assert json.loads(out.read_text())["heading_error_deg"]["median"] == 0.7571

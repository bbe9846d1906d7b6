"""Session files: tracking.csv round trip, counts against truth labels, truth matching,
session.json validation."""
import json

import numpy as np
import pytest

from game import session as sess
from tracking.truth.cycles import Cycle
from tracking.state import OK, TrackingState


def test_tracking_log_round_trip(tmp_path):
    log = sess.TrackingLog(tmp_path / "tracking.csv", flush_every=3)
    nominal = np.array([0.0, -0.2, 0.9])
    for k in range(7):
        st = TrackingState(t=0.04 * k, shoulder=nominal + [0.01 * k, 0, 0], elbow=None, hand=np.array([0.1, 0.2, 0.8]),
                           nominal_shoulder=nominal, status=OK, flags=("rope_slack",) if k == 3 else ())
        log.add(st, st.shoulder_displacement, inside=True, warning=k > 4, cycle=1,
                truth_shoulder=nominal + [0.0, 0.02, 0])
    log.close()
    cols = sess.read_tracking_csv(tmp_path / "tracking.csv")
    assert np.allclose(cols["t"], 0.04 * np.arange(7))
    assert np.allclose(cols["shoulder_x"], 0.01 * np.arange(7))
    assert np.all(np.isnan(cols["elbow_x"]))
    assert np.allclose(cols["truth_displacement"], 0.02)
    assert list(cols["flags"]) == ["", "", "", "rope_slack", "", "", ""]
    assert list(cols["warning"]) == [0, 0, 0, 0, 0, 1, 1]


def test_bad_csv_names_file_and_column(tmp_path):
    p = tmp_path / "tracking.csv"
    p.write_text("t,foo\n1,2\n")
    with pytest.raises(ValueError, match=r"tracking\.csv:1: expected .*missing column\(s\) shoulder_x"):
        sess.read_tracking_csv(p)
    p.write_text(",".join(sess.CSV_COLUMNS) + "\n" + ",".join(["x"] * len(sess.CSV_COLUMNS)) + "\n")
    with pytest.raises(ValueError, match=r"tracking\.csv:2: field 't': expected a number, got 'x'"):
        sess.read_tracking_csv(p)


def test_counts_and_agreement():
    cycles = [
        {"verdict": "proper", "truth_label": "proper"},
        {"verdict": "compensatory", "truth_label": "compensatory"},
        {"verdict": "compensatory", "truth_label": "transition"},
        {"verdict": "proper", "truth_label": "compensatory"},
    ]
    c = sess.counts(cycles)
    assert (c["cycles"], c["proper"], c["compensatory"]) == (4, 2, 2)
    assert c["truth"] == {"proper": 1, "compensatory": 2, "transition": 1}
    assert c["agreement"]["judged_against_truth"] == 3 and c["agreement"]["correct"] == 2
    assert c["agreement"]["transition_compensatory"] == 1
    assert "truth" not in sess.counts([{"verdict": "proper"}])


def test_match_truth_by_overlap():
    truth = [Cycle(0, 0.0, 4.6, "proper", 0.0, 0.05), Cycle(1, 4.6, 9.2, "compensatory", 0.7, 0.2)]
    assert sess.match_truth(4.8, 9.3, truth).index == 1
    assert sess.match_truth(0.2, 4.5, truth).index == 0
    assert sess.match_truth(3.0, 6.2, truth) is None or sess.match_truth(3.0, 6.2, truth).index == 1
    assert sess.match_truth(20.0, 24.0, truth) is None


def test_read_session_checks_format(tmp_path):
    with pytest.raises(FileNotFoundError, match="session.json"):
        sess.read_session(tmp_path)
    (tmp_path / "session.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="field 'format'"):
        sess.read_session(tmp_path)
    (tmp_path / "session.json").write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        sess.read_session(tmp_path)
    sess.write_json_atomic(tmp_path / "session.json", {"format": sess.FORMAT, "cycles": [], "settings": {},
                                                       "x": np.float64(np.nan)})
    with pytest.raises(ValueError, match="missing field 'counts'"):
        sess.read_session(tmp_path)
    assert json.loads((tmp_path / "session.json").read_text())["x"] is None


def test_rule_cycle_labels_by_the_fraction_of_time_outside():
    from tracking.truth.cycles import rule_cycle

    t = np.arange(0, 10, 0.01)
    d = np.where((t >= 2.0) & (t < 3.5), 0.15, 0.02)  # 1.5 s outside 10 cm in [0, 5): 30 %
    c = rule_cycle(3, t, d, 0.0, 5.0, radius=0.10, fraction_allowed=0.20)
    assert c.label == "compensatory" and c.index == 3
    assert c.fraction_outside == pytest.approx(0.30) and c.max_displacement == pytest.approx(0.15)
    assert rule_cycle(3, t, d, 0.0, 5.0, radius=0.10, fraction_allowed=0.30).label == "proper"  # not more than
    assert rule_cycle(4, t, d, 5.0, 10.0, 0.10, 0.20).label == "proper"
    assert rule_cycle(5, t, d, 20.0, 25.0, 0.10, 0.20) is None

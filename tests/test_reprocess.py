"""Cohort reprocessing (``python main.py reprocess``): every recording through the tracker
and the cycle judge, on Dask or one by one, the same bytes either way; a corrupt recording
gives its error line while the others complete."""
import csv
import json

import numpy as np
import pytest

from tracking.evaluation.cohort import find_recordings, reprocess_cohort
from tracking.evaluation.reprocess import COHORT_COLUMNS, reprocess_recording
from tracking.sim.source import SimulatedSource
from tracking.sources.recorder import record
from tracking.truth.end_effector import write_truth


def _simulate(folder, subject, seed, duration=25.0):
    src = SimulatedSource(subject, "demo", seed=seed, duration=duration)
    record(src, folder, truth_writer=lambda out: write_truth(src.truth, out))
    return src


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    root = tmp_path_factory.mktemp("cohort")
    sources = {name: _simulate(root / "study" / name, subject, seed)
               for name, subject, seed in (("a", "S1", 1), ("b", "S2", 2), ("c", "S3", 3))}
    return root, sources


def test_one_recording_gives_the_cycles_of_its_session(cohort):
    root, sources = cohort
    r = reprocess_recording(str(root / "study" / "a"))
    truth = sources["a"].truth
    assert r.subject == "S1" and r.robot_kind == "end-effector" and r.samples > 2500
    assert r.duration_s == pytest.approx(truth.t[-1] - truth.t[0], abs=0.05)
    # the judge segments the laps the scripted patient made (the truth's cycle table), and
    # the demo's first laps are proper movement
    assert abs(len(r.verdicts) - len(truth.cycles)) <= 1 and len(r.verdicts) >= 4
    judged = [v for v in r.verdicts if v.verdict != "unjudged"]
    assert judged and all(v.verdict == "proper" for v in judged)
    starts = np.array([c.t_start for c in truth.cycles])
    assert all(np.min(np.abs(starts - v.t_start)) < 0.5 for v in r.verdicts[1:])


def test_serial_cohort_with_a_corrupt_recording_reports_it_and_completes_the_others(cohort, tmp_path):
    root, _ = cohort
    bad = tmp_path / "bad"
    _simulate(bad, "S4", 4, duration=5.0)
    lines = (bad / "imu.csv").read_text().split("\n")
    lines[50] = lines[50].replace(lines[50].split(",")[3], "oops", 1)
    (bad / "imu.csv").write_text("\n".join(lines))
    recordings = find_recordings([str(root / "study" / "a"), str(bad), str(root / "study" / "b")])
    seen = []
    cohort_summary = reprocess_cohort(recordings, tmp_path / "out", serial=True,
                                      progress=lambda i, o: seen.append((i, o.error)))
    assert [i for i, _ in seen] == [0, 1, 2]
    err = seen[1][1]
    assert "imu.csv:51: field 'gyr_y': expected a number, got 'oops'" in err
    assert cohort_summary["reprocessed"] == 2 and cohort_summary["failed"] == [{"recording": str(bad), "error": err}]
    summaries = sorted((tmp_path / "out" / "recordings").glob("*.json"))
    assert [p.name for p in summaries] == ["000_a.json", "001_bad.json", "002_b.json"]
    assert json.loads(summaries[1].read_text()) == {"recording": str(bad), "error": err}
    with open(tmp_path / "out" / "cycles.csv") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == COHORT_COLUMNS
    assert {r[0] for r in rows[1:]} == {str(root / "study" / "a"), str(root / "study" / "b")}
    a = json.loads(summaries[0].read_text())
    assert a["cycles"] == sum(r[0] == str(root / "study" / "a") for r in rows[1:])


def test_a_folder_is_searched_for_its_recordings_in_name_order(cohort, tmp_path):
    root, _ = cohort
    assert find_recordings([str(root)]) == [str(root / "study" / n) for n in "abc"]
    with pytest.raises(ValueError, match="holds no recording"):
        find_recordings([str(tmp_path)])
    with pytest.raises(ValueError, match="not a recording folder"):
        find_recordings([str(tmp_path / "nothing")])


@pytest.mark.slow
def test_two_dask_workers_write_the_same_bytes_as_one_by_one(cohort, tmp_path):
    root, _ = cohort
    recordings = find_recordings([str(root)])
    serial = reprocess_cohort(recordings, tmp_path / "serial", serial=True)
    dask = reprocess_cohort(recordings, tmp_path / "dask", jobs=2)
    assert serial["reprocessed"] == dask["reprocessed"] == 3
    assert (tmp_path / "serial" / "cycles.csv").read_bytes() == (tmp_path / "dask" / "cycles.csv").read_bytes()
    for p in (tmp_path / "serial" / "recordings").glob("*.json"):
        assert p.read_bytes() == (tmp_path / "dask" / "recordings" / p.name).read_bytes()
    assert (tmp_path / "serial" / "cycles.csv").read_text().count("\n") > 10


@pytest.mark.slow
def test_the_local_clusters_workers_run_without_the_dashboards_monitoring():
    import dask
    from distributed import Client

    from tracking.evaluation.cohort import LOCAL_CLUSTER_CONFIG, local_cluster

    before = {k: dask.config.get(k) for k in LOCAL_CLUSTER_CONFIG}
    with local_cluster(1) as cluster, Client(cluster) as client:
        in_worker = client.run(lambda: {k: dask.config.get(k) for k in LOCAL_CLUSTER_CONFIG})
        assert list(in_worker.values()) == [LOCAL_CLUSTER_CONFIG]
        assert "stealing" not in cluster.scheduler.extensions  # the scheduler took it too
    assert {k: dask.config.get(k) for k in LOCAL_CLUSTER_CONFIG} == before  # this process's config is untouched

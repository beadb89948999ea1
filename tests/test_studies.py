"""Parameter studies: ladders, observed order, Richardson, Pareto front, parallel runs."""
import csv
import json
import math

import numpy as np
import pytest

from mpsfsi.studies import (fastest_within, ladder, observed_order, pareto, richardson, run_one, run_study,
                            write_study)


def test_observed_order_and_richardson_are_exact_for_a_power_law():
    """f = 2 + 3 h^2 on non-halving h: order 2 and the limit 2, to 1e-9."""
    h = np.array([0.1, 0.07, 0.05])
    f = 2 + 3 * h**2
    p = observed_order(h, f)
    assert p == pytest.approx(2.0, abs=1e-9)
    assert richardson(h, f, p) == pytest.approx(2.0, abs=1e-9)


def test_observed_order_nan_when_not_monotone():
    assert np.isnan(observed_order([0.1, 0.05, 0.025], [1.0, 2.0, 1.5]))


def test_ladder_is_the_cartesian_product():
    assert ladder({"a": [1, 2], "b": ["x", "y", "z"]})[4] == {"a": 2, "b": "y"}
    assert len(ladder({"a": [1, 2], "b": ["x", "y", "z"]})) == 6


def test_pareto_front():
    cost = [1, 2, 3, 4]
    err = [0.5, 0.1, 0.2, 0.05]
    assert pareto(cost, err).tolist() == [True, True, False, True]


def test_fastest_within_each_error_level():
    cost = [4, 1, 3, 2]
    err = [0.004, 0.2, -0.03, 0.08]
    assert fastest_within(cost, err) == {0.01: 0, 0.05: 2, 0.10: 3}
    assert fastest_within(cost, err, levels=(0.001,)) == {0.001: None}


def test_parallel_study_equals_serial(tmp_path):
    """Two plate-static runs in two processes give the same metrics as in this process."""
    varies = {"grid": [0.2, 0.1]}
    serial = run_study("plate-static", varies, fixed={"layers": 1})
    parallel = run_study("plate-static", varies, fixed={"layers": 1}, workers=2)
    for a, b in zip(serial, parallel):
        assert a["center_deflection"] == b["center_deflection"]
        assert a["size_dofs"] == b["size_dofs"]
    info = write_study(serial, tmp_path, "center_deflection_vs_mindlin")
    rows = list(csv.DictReader((tmp_path / "study.csv").open()))
    assert [float(r["grid"]) for r in rows] == [0.2, 0.1]
    assert (tmp_path / "front.png").stat().st_size > 0
    assert info["pareto"]


def test_scheduler_without_dask_is_a_clear_error(monkeypatch):
    """Without Dask installed (simulated), a scheduler address is refused naming the fix."""
    import sys

    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # makes the import fail
    with pytest.raises(ValueError, match="Dask is not installed"):
        run_study("plate-static", {"grid": [0.2]}, scheduler="tcp://127.0.0.1:1")


def test_study_against_its_finest_run(tmp_path):
    """With reference = 'finest' the error is measured against the last run, and the
    convergence ladder uses the runs at the other parameters' last values: for
    f = 1 + h^2 there (and a different law elsewhere) the observed order is 2."""
    rows = [{"h": h, "k": k, "f": (1 + h**2) if k == 1 else (5 + h), "wall_time": 1 / h}
            for k in (2, 1) for h in (0.4, 0.2, 0.1)]
    info = write_study(rows, tmp_path, "f", resolution="h", reference="finest", varied=["h", "k"])
    assert info["reference"] == 1.01
    assert abs(info["order"] - 2) < 1e-9
    assert abs(info["extrapolated"] - 1) < 1e-12
    table = list(csv.DictReader((tmp_path / "study.csv").open()))
    for r, row in zip(rows, table):
        assert float(row["f_error_vs_reference"]) == (r["f"] - 1.01) / 1.01
    assert (tmp_path / "convergence.png").stat().st_size > 0
    with pytest.raises(ValueError, match="reference"):
        write_study([{**r, "f": 0.0} for r in rows], tmp_path, "f", reference="finest")


def test_a_failed_run_is_a_row_not_a_lost_study(tmp_path):
    """A run that stops (the rubber gate under the staggered scheme: added-mass
    instability) becomes a 'failed' row with its wall time; the study's table, front
    and fastest settings are those of the runs that finished."""
    failed = run_one("dambreak-gate", "coarse-2d", {"scheme": "css", "t_end": 0.02})
    assert failed["status"].startswith("failed: ") and "added-mass" in failed["status"]
    assert failed["wall_time"] > 0
    rows = [{"dt": 2.0, "status": "ok", "f_rel_error": 0.03, "f": 1.03, "wall_time": 1.0},
            {"dt": 1.0, **{k: failed[k] for k in ("status", "wall_time")}},
            {"dt": 0.5, "status": "ok", "f_rel_error": 0.005, "f": 1.005, "wall_time": 4.0}]
    info = write_study(rows, tmp_path, "f")
    assert info["pareto"] == [0, 2]
    assert info["fastest_within"] == {0.01: 2, 0.05: 0, 0.10: 0}
    table = list(csv.DictReader((tmp_path / "study.csv").open()))
    assert table[1]["status"].startswith("failed") and table[1]["f"] == ""


def test_study_json_is_strict_json_when_the_order_is_undefined(tmp_path):
    """A ladder whose metric is not monotone has no observed order (NaN): study.json writes
    null, as JSON has no NaN (json.loads accepts NaN, strict parsers do not)."""
    rows = [{"h": h, "f": f, "wall_time": 1 / h} for h, f in ((0.4, 1.0), (0.2, 3.0), (0.1, 2.0))]
    info = write_study(rows, tmp_path, "f", resolution="h", reference=2.0)
    assert math.isnan(info["order"])
    text = (tmp_path / "study.json").read_text()
    study = json.loads(text, parse_constant=lambda name: pytest.fail(f"study.json holds {name}"))
    assert study["order"] is None and study["extrapolated"] is None


def test_a_metric_no_run_reports_is_named_with_the_ones_they_do(tmp_path):
    """A misspelled --metric ran every point and printed an empty front; the table is kept."""
    rows = [{"h": h, "status": "ok", "front_x": 1.0 + h, "front_x_rel_error": h, "wall_time": 1 / h} for h in (0.2, 0.1)]
    with pytest.raises(ValueError, match=r"metric = 'front_x_finl': no run reports it \(did you mean 'front_x'\?\); "
                                         r"they report front_x .*study.csv"):
        write_study(rows, tmp_path, "front_x_finl")
    assert len(list(csv.DictReader((tmp_path / "study.csv").open()))) == 2
    with pytest.raises(ValueError, match="metric = None: no run reports it"):
        write_study(rows, tmp_path, None)


def test_the_first_point_of_a_case_runs_after_an_untimed_warm_up(monkeypatch):
    """The first run in a process loads the Numba kernels (about a second); a study point is
    timed after three untimed steps of it, once per case and process."""
    import mpsfsi.studies as studies

    calls = []
    real = studies.run_case

    def recording(case, preset, overrides, progress=True):
        calls.append(dict(overrides))
        return real(case, preset, overrides, progress=progress)

    monkeypatch.setattr(studies, "run_case", recording)
    monkeypatch.setattr(studies, "_WARMED", set())
    for l0 in (0.0146, 0.0146):
        assert run_one("dambreak", "coarse", {"l0": l0, "t_end": 0.01})["status"] == "ok"
    assert calls == [{"l0": 0.0146, "t_end": 0.003}, {"l0": 0.0146, "t_end": 0.01}, {"l0": 0.0146, "t_end": 0.01}]

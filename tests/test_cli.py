"""The command line: list, run, summary.json and probes.csv, and refused input."""
import csv
import json

import numpy as np
import pytest

from mpsfsi.cli import main


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "plate-static" in out and "plate-vibration" in out


def test_run_writes_summary_and_probes(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "plate-static", "--set", "grid=0.08", "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["case"] == "plate-static" and summary["preset"] == "coarse"
    assert summary["parameters"]["grid"] == 0.08
    assert summary["sizes"]["elements"] == 5 * 5 * 2
    assert set(summary["versions"]) >= {"numpy", "scikit-fem", "pyamg", "gmsh"}
    m = summary["metrics"]["center_deflection"]
    assert set(m) == {"value", "reference", "rel_error", "unit"} and m["unit"] == "m"
    assert m["rel_error"] == pytest.approx((m["value"] - m["reference"]) / m["reference"])
    assert summary["metrics"]["solve_time"]["reference"] is None
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.reader((out / "probes.csv").open()))
    assert rows[0][0] == "t" and "center_uy" in rows[0]
    assert float(rows[1][rows[0].index("center_uy")]) == m["value"]


@pytest.mark.parametrize("argv, match", [
    (["run", "plate-statc"], "did you mean 'plate-static'"),
    (["run", "plate-static", "--preset", "fien"], "did you mean 'fine'"),
    (["run", "plate-static", "--set", "gird=0.02"], "did you mean 'grid'"),
    (["run", "plate-static", "--set", "grid"], "expected key=value"),
    (["run", "plate-static", "--set", "layers=two"], "expected a int"),
    (["run", "plate-static", "--set", "E=-1"], "material.E = -1.0"),
    (["run", "plate-static", "--set", "element=Hex27"], "element = 'Hex27'"),
    (["run", "dambreak", "--set", "l0=0"], "l0 = 0.0: must be a number > 0"),
    (["run", "plate-static", "--checkpoint-every", "nan"], "--checkpoint-every nan: must be >= 0 seconds"),
    (["run", "hydrostatic-tank", "--set", "l0=0"], "l0 = 0.0: must be a number > 0"),
    (["study", "plate-static", "--vary", "grid=0.2", "--reference", "finest"], "name the metric"),
    (["study", "plate-static", "--vary", "grid=0.2", "--reference", "best", "--metric", "center_deflection"],
     "give a number or 'finest'"),
])
def test_bad_input_exits_nonzero_and_writes_nothing(tmp_path, capsys, argv, match):
    out = tmp_path / "never"
    assert main([*argv, "--out", str(out)]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_output_path_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    assert main(["run", "plate-static", "--out", str(f / "sub")]) == 2
    assert "cannot write there" in capsys.readouterr().err


def test_divergence_is_reported_with_exit_code_3(tmp_path, capsys, monkeypatch):
    """A diverging solve stops the CLI with its message (which step, what to change), exit 3."""
    from mpsfsi.errors import DivergenceError
    from mpsfsi.structure.body import ElasticStructure

    def fail(self, f=None):
        raise DivergenceError("plate, load step 1: Newton did not converge; use more load steps")

    monkeypatch.setattr(ElasticStructure, "solve_static", fail)
    assert main(["run", "plate-static", "--out", str(tmp_path / "x"), "--no-progress"]) == 3
    err = capsys.readouterr().err
    assert "diverged" in err and "load step 1" in err


def test_a_run_that_diverges_keeps_its_samples(tmp_path, capsys):
    """The staggered (CSS) 2D gate in water that holds tension stops at the added-mass
    instability at cycle 3: the samples of cycles 0-2 (every 1e-4 s) are in probes.csv
    and the message says where."""
    from mpsfsi.io.summary import read_probes

    out = tmp_path / "css"
    argv = ["run", "dambreak-gate", "--preset", "coarse-2d", "--set", "scheme=css", "--set", "cavitation=false", "--set", "t_end=0.005",
            "--set", "output_interval=1e-4", "--out", str(out), "--no-progress"]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert "added-mass instability" in err and "probes.csv" in err
    t, probes, _ = read_probes(out / "probes.csv")
    np.testing.assert_allclose(t, [0.0, 1e-4, 2e-4], atol=1e-12)
    assert np.all(np.isfinite(probes["C_ux"])) and probes["C_ux"][0] == 0.0

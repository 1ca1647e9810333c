"""``alphanav sim --array``: accelerometer-array epochs from the same truth, built-in and user-defined geometries."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from alphanav.estimator.accel_array import AccelArray, ArrayGeometryError
from alphanav.tools.cli import main
from alphanav.tools.sim import simulate
from alphanav.tools.sim.accel_array import ArraySimulator, geometry, ideal_measurements
from alphanav.tools.sim.presets import grade_errors


def test_user_geometries_from_toml(tmp_path: Path) -> None:
    p = tmp_path / "tri.toml"
    p.write_text('[accel_array]\nname = "tri"\ntriads_b_m = [[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0], [0, 0, 0.2]]\n')
    a = AccelArray(geometry(str(p)))
    assert a.n == 12 and a.config.name == "tri"
    q = tmp_path / "bad.toml"
    q.write_text("[accel_array]\npositions_b_m = " + str([[0, 0, 0]] * 6) + "\naxes_b = " + str([[1, 0, 0]] * 6) + "\n")
    with pytest.raises(ArrayGeometryError, match="rank"):
        AccelArray(geometry(str(q)))
    with pytest.raises(ValueError, match="unknown accelerometer array"):
        geometry("hexagon")


def test_array_errors_come_from_the_grade_per_accelerometer() -> None:
    res = simulate("car-figure8", duration_s=2.0, seed=5, grade="ideal", rate_hz=200.0)
    arr = AccelArray(geometry("cube-6"))
    model = grade_errors("industrial").accel.to_si()
    y_true = ideal_measurements(res, arr)
    y, bias = ArraySimulator(arr, model, seed=5, rate_hz=200.0).step(y_true)
    resid = y - y_true * ArraySimulator(arr, model, seed=5, rate_hz=200.0).scale - bias
    # what is left is white noise of the grade's density at 200 Hz, independent per accelerometer
    assert resid.std() == pytest.approx(model.noise_density * np.sqrt(200.0), rel=0.1)
    assert np.max(np.abs(np.corrcoef(resid.T) - np.eye(arr.n))) < 0.15
    # the same seed draws the same errors
    y2, _ = ArraySimulator(arr, model, seed=5, rate_hz=200.0).step(y_true)
    np.testing.assert_array_equal(y, y2)


def test_sim_cli_writes_the_array_file_and_refuses_a_bad_geometry(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(
            ["sim", "car-figure8", "--duration", "0.5", "--out", str(out), "--array", "paper-12", "--no-progress"]
        )
    assert rc == 0
    lines = (out / "sim_array.csv").read_text().splitlines()
    assert lines[0].startswith("# paper-12") and "cond(H) 2.24" in lines[0]
    assert lines[1].split(",")[:3] == ["time_sensor_s", "seq", "f_1_mps2"] and len(lines[1].split(",")) == 14
    assert len(lines) == 2 + 500
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "[accel_array]\npositions_b_m = " + str([[0, 0, 0]] * 6) + "\naxes_b = " + str([[1, 0, 0]] * 6) + "\n"
    )
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["sim", "car-figure8", "--duration", "0.5", "--out", str(out), "--array", str(bad), "--no-progress"])
    assert rc == 2 and "rank 1 < 6" in err.getvalue()

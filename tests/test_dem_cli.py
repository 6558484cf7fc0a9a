"""The ``screenfem dem`` command line (screenfem.dem.cli.main)."""

import json

import numpy as np
import pytest

pytest.importorskip("numba")

from screenfem.dem.cli import main  # noqa: E402


def test_bench_json(capsys):
    assert main(["bench", "--n", "300", "--steps", "20", "--repeats", "1", "--json"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out)  # exactly one JSON object, nothing else
    assert data["n"] == 300
    assert data["steps"] == 20
    assert data["threads"] == 1
    assert data["particle_steps_per_s"] > 1e5


@pytest.mark.parametrize("argv", [
    ["bench", "--n", "-5", "--json"], ["bench", "--steps", "x"], [], ["run", "--n", "10"],
    ["run", "--out", "x", "--pressure", "-1"], ["run", "--out", "x", "--threads", "0"],
])
def test_bad_input_one_line_error(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code != 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "error" in err


def test_run_and_resume(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "--n", "80", "--pressure", "2e-6", "--seed", "3", "--out", str(out),
            "--quiet", "--d0-fraction", "0.02"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert abs(first["pressure"] / 2e-6 - 1) <= 0.02
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n"] == 80
    assert summary["method"] == "hertz-scaling"
    with np.load(out / "inflation.npz") as z:
        assert z["positions_after"].shape == (80, 2)
    # a second run into the same directory must refuse, a resume must reproduce
    assert main(argv) == 1
    assert "resume" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 0
    assert json.loads(capsys.readouterr().out) == first
    assert summary["params"]["numerics"]["threads"] == 1


def test_run_threads_reach_the_protocol(tmp_path, capsys):
    out = tmp_path / "run2"
    assert main(["run", "--n", "80", "--pressure", "2e-6", "--seed", "3", "--out", str(out),
                 "--quiet", "--d0-fraction", "0.02", "--no-deflate", "--threads", "2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["params"]["numerics"]["threads"] == 2
    assert abs(summary["pressure"] / 2e-6 - 1) <= 0.02


def test_bench_example_writes_json(tmp_path, capsys):
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).parents[1] / "examples" / "bench_dem.py"
    spec = importlib.util.spec_from_file_location("bench_dem", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "b.json"
    assert mod.main(["--sizes", "200", "400", "--steps", "20", "--repeats", "1", "--no-lammps",
                     "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["screenfem"]["n"] for r in rows] == [200, 400]
    assert all(r["screenfem"]["particle_steps_per_s"] > 1e5 for r in rows)
    assert "M particle-steps/s" in capsys.readouterr().out

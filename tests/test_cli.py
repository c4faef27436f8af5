"""The ``smgym`` command end to end: JSON keys of the issue, plots, errors and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from smgym.cli import main

KEYS = {
    "duration_s", "completed", "steps", "tracking_rms", "tracking_max", "max_sigma", "max_violation",
    "chattering_bound", "min_f_ar", "active_fraction", "unsupervised", "blocked", "supervisor_us_per_step",
}


def test_run_writes_json_and_plot(tmp_path, capsys):
    js, png = tmp_path / "out" / "r.json", tmp_path / "r.png"
    assert main(["run", "paper-puma560", "--json", str(js), "--plot", str(png), "--set", "t_max=1.0"]) == 0
    data = json.loads(js.read_text())
    assert KEYS <= set(data)
    assert set(data["max_sigma"]) == set(data["chattering_bound"])
    assert len(data["max_sigma"]) == 23
    assert data["completed"] is False and data["duration_s"] == pytest.approx(1.0)  # t_max cut the run short
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 50_000
    out = capsys.readouterr().out
    assert "NOT finished" in out and "max sigma" in out


@pytest.mark.parametrize("law", ["pinv", "qp"])
def test_other_laws_run(tmp_path, law):
    js = tmp_path / "r.json"
    assert main(["run", "paper-6r", "--law", law, "--set", "t_max=0.5", "--json", str(js)]) == 0
    assert json.loads(js.read_text())["law"] == law


def test_errors_exit_2_with_a_message(capsys):
    assert main(["run", "no-such-scenario"]) == 2
    assert "unknown scenario 'no-such-scenario'" in capsys.readouterr().err
    assert main(["run", "paper-6r", "--set", "supervisor.alpha=5000"]) == 2
    assert "Ts * alpha" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["run", "paper-6r", "--law", "nope"])


def test_list_and_console_script(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    from smgym import scenario
    from smgym.envs import ENV_IDS

    names = scenario.available()
    assert {"paper-6r", "paper-puma560", "iiwa-track"} <= set(names)
    assert lines[: len(names)] == names
    assert [line.split()[0] for line in lines[len(names):]] == list(ENV_IDS)
    proc = subprocess.run([sys.executable, "-m", "smgym.cli", "run", "paper-6r", "--filter", "none"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "filter=none" in proc.stdout


def test_run_writes_a_gif_of_the_case_study(tmp_path):
    import imageio.v3 as iio
    import numpy as np

    out = tmp_path / "puma.gif"
    assert main(["run", "paper-puma560", "--gif", str(out), "--fps", "2"]) == 0
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 9  # 4.457 s at 2 frames per simulated second: t = 0, 0.5, ..., 4.0
    assert frames.shape[1:3] == (300, 400)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).max() > 50  # the arm moved
    assert iio.immeta(out)["duration"] == 500  # ms per frame: real time

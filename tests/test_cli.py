"""The ``smgym`` command end to end: JSON keys of the issue, plots, errors and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from smgym.cli import main

KEYS = {
    "duration_s", "completed", "steps", "tracking_rms", "tracking_max", "max_sigma", "max_violation",
    "chattering_bound", "min_f_ar", "active_fraction", "unsupervised", "blocked", "law_fallbacks", "notes",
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
    rows = [line.split() for line in lines[1: len(names) + 1]]
    assert [r[0] for r in rows] == names
    # `smgym run` accepts the tracking scenarios and says so; reach tasks are environments only
    kinds = {r[0]: r[1] for r in rows}
    assert kinds == {n: "run" if scenario.load(n).reference is not None else "env" for n in names}
    assert kinds["planar6r-reach"] == kinds["panda-reach"] == "env" and kinds["paper-6r"] == "run"
    assert [line.split()[0] for line in lines[len(names) + 2:]] == list(ENV_IDS)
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



@pytest.mark.parametrize("name, env_id", [("planar6r-reach", "smgym/Planar6R-Reach-v0"),
                                          ("panda-reach", "smgym/Panda-Reach-v0")])
def test_run_refuses_a_reach_scenario_in_one_line(capsys, name, env_id):
    """A reach task has no path for the case-study loop: one line says so and where to run it (issue 9.1)."""
    assert main(["run", name]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("smgym: error: ") and "Traceback" not in err
    assert "reach task" in err and env_id in err and "paper-6r" in err


def test_a_closed_pipe_ends_quietly():
    """`smgym run paper-6r | head`: the reader goes away before the summary is written (issue 9.9)."""
    proc = subprocess.Popen([sys.executable, "-m", "smgym.cli", "run", "paper-puma560", "--set", "t_max=0.05"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # like `head` that has read its lines
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert b"Traceback" not in err and b"BrokenPipeError" not in err, err.decode()


def test_json_is_the_same_on_every_run_and_timings_are_opt_in(tmp_path):
    """`make demo` rewrites the committed JSON: it must not change when nothing but the clock did (issue 9.10)."""
    a, b, c = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    args = ["run", "paper-puma560", "--set", "t_max=0.3"]
    assert main([*args, "--json", str(a)]) == 0 and main([*args, "--json", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert "timing" not in json.loads(a.read_text()) and "wall_s" not in json.loads(a.read_text())
    assert main([*args, "--json", str(c), "--timing"]) == 0
    timing = json.loads(c.read_text())["timing"]
    assert set(timing) == {"supervisor_us_per_step", "wall_s"} and timing["supervisor_us_per_step"] > 0


def test_a_q0_override_runs_with_a_note(tmp_path, capsys):
    """`--set q0=...` drops the paper's ep0 check and says so in the summary (issue 9.8)."""
    js = tmp_path / "r.json"
    q0 = "q0=[0.0, 1.0, 1.0, 1.0, 0.7, 1.5]"
    assert main(["run", "paper-6r", "--set", q0, "--set", "t_max=0.2", "--json", str(js)]) == 0
    notes = json.loads(js.read_text())["notes"]
    assert len(notes) == 1 and "ep0" in notes[0]
    assert f"note: {notes[0]}" in capsys.readouterr().out


def conflict_file(tmp_path):
    """The minimal scenario of test_scenarios with q2 held within 0 +- 0.1 and within 1 +- 0.1 at once, the qp law,
    and an arm at (nearly) rest (tiny gains)."""
    from test_scenarios import MINIMAL

    text = MINIMAL.replace("Kp_max = 10.0", "Kp_max = 1e-6").replace("lambda_dot_max = 1.0", "lambda_dot_max = 1e-6")
    text = text.replace("u_plus = 1.0", 'u_plus = 1.0\nlaw = "qp"\ninitial = "reach"')
    text = text.replace("t_max = 5.0", "t_max = 0.05")
    text = text.replace('joints = ["q2"]\nmax = 2.0', 'joints = ["q2", "q2"]\nnames = ["low", "high"]\n'
                        'lower = [-0.1, 0.9]\nupper = [0.1, 1.1]')
    assert text.count("q2") == 2
    f = tmp_path / "conflict.toml"
    f.write_text(text)
    return f


def test_the_summary_reports_the_qp_laws_fallbacks(tmp_path, capsys):
    """Both rows of ``conflict_file`` active: eq. (25) is infeasible at every sample, and the summary and the printout
    say how often the law fell back to eq. (35) (issue 9.13)."""
    f, js = conflict_file(tmp_path), tmp_path / "r.json"
    assert main(["run", str(f), "--json", str(js)]) == 0
    s = json.loads(js.read_text())
    assert s["law_fallbacks"] == s["steps"] == 51
    assert "fell back to eq. (35): 51 steps" in capsys.readouterr().out

"""How the rooms talk: through public names only, and the core needs numpy alone (issue 9.12, 9.14)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("smgym", "benchmarks", "baselines", "tests")


def private_reads(path: Path, root: Path = ROOT) -> list[str]:
    """``obj._name`` reads where ``obj`` is not ``self``/``cls`` and ``_name`` is not an attribute, function or class
    the file itself defines: a module reading another module's private state."""
    tree = ast.parse(path.read_text())
    own = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store)}
    own |= {n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    out = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")):
            continue
        if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls") or node.attr in own:
            continue
        out.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)}")
    return out


def test_no_module_reads_another_modules_private_state():
    found = [hit for folder in FOLDERS for path in sorted((ROOT / folder).rglob("*.py")) for hit in private_reads(path)]
    assert found == []


def test_the_check_finds_a_private_read(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f(env):\n    return env._kin, env.kin\n")
    ok = tmp_path / "ok.py"
    ok.write_text("class A:\n    def __init__(self):\n        self._x = 1\n\n    def same(self, other):\n"
                  "        return other._x\n")
    assert private_reads(bad, tmp_path) == ["bad.py:2: env._kin"] and private_reads(ok, tmp_path) == []


BLOCKER = """
import importlib.abc, sys
BLOCK = {"gymnasium", "pybullet", "pybullet_data", "daqp", "quadprog", "matplotlib", "fcl", "torch",
         "stable_baselines3", "imageio", "PIL", "numba", "llvmlite"}

class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCK:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)

sys.meta_path.insert(0, Blocker())
"""


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_the_core_runs_a_case_study_with_numpy_alone():
    """The README's claim: robots, constraints, resolution, supervisor, control, scenario, casestudy and metrics
    need numpy only. With every other dependency made unimportable, both case-study laws that need no solver run,
    and the qp law says what it needs."""
    proc = run_python(BLOCKER + """
from smgym import casestudy, metrics, scenario
for law in ("transpose", "pinv"):
    s = metrics.summary(casestudy.run(scenario.load("paper-puma560", ["t_max=0.05", "law='" + law + "'"])))
    print(law, s["steps"])
try:
    casestudy.run(scenario.load("paper-puma560", ["t_max=0.05", "law='qp'"]))
except ImportError as e:
    print("qp:", e)
""")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["transpose 101", "pinv 101",
                                        "qp: the qp law (eq. 25) needs daqp (pip install daqp)"]


@pytest.mark.parametrize("module", ["smgym.supervisor", "smgym.scenario", "smgym.casestudy", "smgym.filters"])
def test_the_qp_solver_is_loaded_only_when_used(module):
    proc = run_python(f"import sys, {module}; print('daqp' in sys.modules)")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "False"

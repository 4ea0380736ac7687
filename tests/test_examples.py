"""The examples of docs/tutorial.md run as a user runs them, and the tutorial shows their real code.

Each script runs in a subprocess from an empty temporary working directory, which must stay empty.
The brachistochrone's minimum time is checked against the cycloid's (root-found independently in
tests/test_brachistochrone.py: 1.80161 s)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_brachistochrone import cycloid_time

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
MDO = Path(sys.executable).with_name("mdo")


def _run(args, cwd, extra_env=None, timeout=300):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", **(extra_env or {}))
    env.pop("OPENMDAO_WORKDIR", None)
    res = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, f"{args} failed:\n{res.stdout}\n{res.stderr}"
    return res.stdout


def _number(pattern, text):
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in:\n{text}"
    return float(m.group(1))


def test_brachistochrone_script(tmp_path):
    out = _run([sys.executable, str(EXAMPLES / "brachistochrone_script.py")], tmp_path)
    assert "NLP converged: True" in out
    assert _number(r"minimum time: ([0-9.]+) s", out) == pytest.approx(cycloid_time(), abs=2e-4)
    # the ExecComp next to the trajectory sees the same time: 10 m over it
    assert _number(r"mean speed along x: ([0-9.]+) m/s", out) == pytest.approx(10.0 / cycloid_time(), rel=2e-4)
    assert "\ncertified" in out
    assert list(tmp_path.iterdir()) == []


def test_study_from_python(tmp_path):
    out = _run([sys.executable, str(EXAMPLES / "study_from_python.py")], tmp_path)
    assert _number(r"NLP by hand: ([0-9.]+) s", out) == pytest.approx(cycloid_time(), abs=2e-4)
    assert "pipeline: certified True" in out
    assert _number(r"refined time ([0-9.]+) s", out) == pytest.approx(cycloid_time(), abs=2e-4)
    assert _number(r"run: best ([0-9.]+) s", out) == pytest.approx(cycloid_time(), abs=2e-4)
    for f in ("summary.json", "runs.csv", "table.md", "figures", "histories"):
        assert f in out.split("files:")[1]
    assert list(tmp_path.iterdir()) == []


def test_fmu_component_example(tmp_path):
    out = _run([sys.executable, str(EXAMPLES / "fmu_component.py")], tmp_path)
    rows = {line.split()[0]: [float(v) for v in line[line.index("[") + 1:line.index("]")].split()]
            for line in out.splitlines() if "[" in line}
    # the surrogate's own laws: fuel flow = throttle * mdot_max (60 kg/s here), thrust = fuel flow * g0 * Isp
    assert rows["mdot"] == pytest.approx([60.0, 60.0, 54.0])
    for thrust, mdot, isp in zip(rows["thrust"], rows["mdot"], rows["isp"]):
        assert thrust * 1e3 == pytest.approx(mdot * 9.80665 * isp, rel=1e-5)
    assert _number(r"largest relative difference to central differences: ([0-9.e+-]+)", out) < 1e-5
    assert list(tmp_path.iterdir()) == []


def test_tutorial_study_commands(tmp_path):
    """`mdo check` and `mdo run --strategy heuristic` on the tutorial's study, then `mdo report`."""
    env = {"PYTHONPATH": str(EXAMPLES)}
    study = str(EXAMPLES / "brachistochrone.yaml")
    text = _run([str(MDO), "check", study], tmp_path, env)
    assert "phase descent: brachistochrone_ode:BrachistochroneODE" in text
    assert "theta: [0.01, 3.10669] rad" in text  # 178 deg in the ODE's units
    forward = _run([str(MDO), "check", str(EXAMPLES / "brachistochrone_forward.yaml")], tmp_path, env)
    assert "constraint v path (points): lower 0 " in forward  # the extension adds it over the base study
    assert "outputs: results/brachistochrone_forward" in forward
    res = tmp_path / "res"
    out = _run([str(MDO), "run", study, "--strategy", "heuristic", "--out", str(res)], tmp_path, env)
    assert _number(r"\| heuristic \| - \| 1/1 \| ([0-9.]+) \|", out) == pytest.approx(cycloid_time(), abs=2e-4)
    for f in ("summary.json", "runs.csv", "table.md", "n2.html", "study.yaml", "figures/trajectory.png",
              "histories/heuristic_1_refined.csv", "solutions/heuristic_1.json"):
        assert (res / f).exists(), f
    assert _run([str(MDO), "report", str(res)], tmp_path, env).strip() == (res / "table.md").read_text().strip()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_tutorial_shows_the_examples():
    """Every code block of the tutorial that names an examples/ file is a verbatim excerpt of it."""
    text = (ROOT / "docs" / "tutorial.md").read_text()
    blocks = re.findall(r"<!-- from (examples/[\w./]+) -->\s*```\w*\n(.*?)```", text, re.S)
    assert len(blocks) >= 4
    for path, block in blocks:
        assert block.strip() in (ROOT / path).read_text(), f"the tutorial's block from {path} is not in the file"

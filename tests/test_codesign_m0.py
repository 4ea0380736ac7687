"""Co-design the other way round (studies/ssto_codesign_m0.yaml): the initial mass m0 free and minimised for a
required payload. The study keys and their bad-input messages (file, line, key; exit code 2 through the command),
m0 as one design variable in both transcriptions (the first segment's mass tied to it in multiple shooting, the
first phase's initial state fed from it in single shooting), exact totals with respect to it and the vehicle's
design variables, AIDEA's batch evaluation equal to the model for distinct m0, the strategies keeping a guess's own
m0, the tables reporting m0 and the payload; and (slow) a solve from the heuristic start, certified, checked by
the dual problem: the payload maximised at m0 fixed to the optimum is the required payload."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mdo.study import StudyError, load

ROOT = Path(__file__).resolve().parents[1]
M0 = ROOT / "studies" / "ssto_codesign_m0.yaml"
CODESIGN = ROOT / "studies" / "ssto_codesign.yaml"
ASCENT = ROOT / "studies" / "ssto_ascent.yaml"
G0 = 9.80665
M0_DV = "initial_state.m"
DVS = ("vehicle_inputs.S_ref", "vehicle_inputs.F_vac", "vehicle_inputs.ab_scale", M0_DV)


def _dry_mass(S_ref, F_vac, scale):
    """The vehicle model of docs/physics.md by hand: 88 kg/m^2, T/W 60, 257 kg per kg/s, 4 t of systems."""
    return 88.0 * S_ref + F_vac / (60.0 * G0) + 257.0 * 50.0 * scale + 4000.0


def _line_of(path: Path, marker: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if marker in line)


# --- the study keys --------------------------------------------------------------------------------------
def test_m0_study_reads_the_free_initial_mass_and_the_payload_constraint():
    st = load(str(M0))
    o = st.objective
    im = o.initial_mass
    assert (im.phase, im.state, im.units) == ("airbreathing", "m", "kg")
    assert (im.lower, im.upper, im.ref, im.start) == (150e3, 260e3, 10e3, 247e3)
    assert (o.phase, o.name, o.loc, o.scale, o.offset) == ("airbreathing", "m", "initial", 1.0, 0.0)
    assert o.label == "m0" and o.units == "kg" and o.report_sign == 1.0 and o.reported(2.0e5) == 2.0e5
    assert o.payload_mass == ("rocket", "m") and o.payload_terms == {"m_dry": 1.0} and o.vehicle_terms == {}
    assert o.payload_equals == 1000.0 and o.payload_lower is None and o.payload_ref == 1000.0
    assert st.vehicle.m0_objective is o
    from mdo.study.describe import describe  # what `mdo check` prints

    assert ("airbreathing.initial.m free in [150000, 260000] kg; payload rocket.final.m - 1 * vehicle.m_dry == "
            "1000 kg") in describe(st)
    # the payload of a flown solution: final mass minus the design's dry mass
    assert o.payload_of({"rocket": {"m": 41000.0}}, {"m_dry": np.array([39500.0])}) == 1500.0
    # the studies it is built on keep a fixed m0
    assert load(str(CODESIGN)).objective.initial_mass is None and load(str(CODESIGN)).vehicle.m0_objective is None


BAD = [
    # (id, base, body, key, phrase)
    ("fixed_payload_without_free_m0", CODESIGN, """
     objective:
       payload: {mass: rocket.m, minus: m_dry, lower: null, equals: 1 t}   # MARK
     """, "objective.payload.equals", "objective.initial_mass {state, lower, upper} (m0 free"),
    ("free_m0_without_payload", ASCENT, """
     objective:
       initial_mass: {lower: 150 t, upper: 260 t}   # MARK
     """, "objective.initial_mass", "objective.payload {mass, minus, lower or equals} expected"),
    ("no_required_payload", M0, """
     objective:
       payload: {equals: null}   # MARK
     """, "objective.payload", "needs the payload it must carry"),
    ("no_lower", M0, """
     objective:
       initial_mass: {lower: null}   # MARK
     """, "objective.initial_mass.lower", "needs bounds: lower (kg) expected"),
    ("no_upper", M0, """
     objective:
       initial_mass: {upper: null}   # MARK
     """, "objective.initial_mass.upper", "needs bounds: upper (kg) expected"),
    ("reversed", M0, """
     objective:
       initial_mass: {lower: 260 t, upper: 150 t}   # MARK
     """, "objective.initial_mass.upper", "lower < upper expected, found lower 260000 kg, upper 150000 kg"),
    ("past_the_state_bounds", M0, """
     objective:
       initial_mass: {upper: 300 t}   # MARK
     """, "objective.initial_mass.upper", "within the bounds of state 'm' of phase 'airbreathing'"),
    ("start_outside", M0, """
     initial:
       m: 140 t   # MARK
     """, "initial.m", "outside its bounds [150000, 260000] kg"),
    ("lower_and_equals", M0, """
     objective:
       payload: {lower: 0 kg}   # MARK
     """, "objective.payload.lower", "lower and equals exclude each other"),
    ("not_a_state", M0, """
     objective:
       initial_mass: {state: mm}   # MARK
     """, "objective.initial_mass.state", "did you mean 'm'"),
    ("bad_units", M0, """
     objective:
       initial_mass: {lower: 150 m}   # MARK
     """, "objective.initial_mass.lower", "kg"),
]


@pytest.mark.parametrize("name,base,body,key,phrase", BAD, ids=[b[0] for b in BAD])
def test_bad_m0_input_names_file_line_and_key(name, base, body, key, phrase, tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text(f"extends: {base}\n" + textwrap.dedent(body))
    with pytest.raises(StudyError) as info:
        load(str(path))
    err = info.value
    msg = str(err)
    assert err.key == key, msg
    assert phrase in msg, msg
    assert err.file == str(path) and err.line == _line_of(path, "MARK"), msg


def test_the_command_says_it_in_one_line_with_exit_code_2(tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text(f"extends: {M0}\nobjective:\n  initial_mass: {{lower: 260 t, upper: 150 t}}\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENMDAO_REPORTS="0")
    proc = subprocess.run([sys.executable, "-m", "mdo.cli", "check", str(path)], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0] == (f"mdo: error: file {path}, line 3, key objective.initial_mass.upper: lower < upper "
                        "expected, found lower 260000 kg, upper 150000 kg")


# --- the model -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def heuristic_ms():
    """The minimum-m0 NLP at the heuristic start (multiple shooting, zero defects), m0 = 247 t."""
    from mdo.study import strategies
    from mdo.transcription.guess import set_guess, single_to_multiple

    st = load(str(M0))
    prob, traj = st.build("multiple", driver=False)
    set_guess(prob, traj, single_to_multiple(traj, strategies.heuristic(st).guesses[0]))
    prob.run_model()
    return st, prob, traj


def test_m0_is_the_objective_and_the_first_segments_mass(heuristic_ms):
    st, prob, _ = heuristic_ms
    dvs = prob.model.get_design_vars(recurse=True, use_prom_ivc=True)
    cons = prob.model.get_constraints(recurse=True, use_prom_ivc=True)
    assert set(DVS) <= set(dvs)
    # multiple shooting: the first segment's mass is an NLP variable, tied to m0 by a linear equality
    assert dvs["airbreathing.design.states:m"].get("indices") is None
    link = cons["initial_state_link.m"]
    assert link["equals"] == 0.0 and link["linear"]
    bounds = cons["bounds:initial_state:m"]
    assert bounds["linear"] and bounds["lower"] == pytest.approx(150e3) \
        and bounds["upper"] == pytest.approx(260e3) and bounds["ref"] == 10e3
    pay = cons["objective.payload"]
    assert pay["equals"] == 1000.0 and pay["ref"] == 1000.0  # 1 t, its 1 t reference
    assert prob.get_val(M0_DV)[0] == 247e3
    assert prob.get_val("airbreathing.design.states:m")[0] == 247e3
    assert prob.get_val("initial_state_link.m")[0] == 0.0
    assert prob.get_val("objective.J")[0] == 247e3
    m_dry = _dry_mass(300.0, 4e6, 1.0)
    assert prob.get_val("vehicle.m_dry")[0] == pytest.approx(m_dry, rel=1e-14)
    assert prob.get_val("objective.payload")[0] == pytest.approx(
        prob.get_val("rocket.propagate.x_final:m")[-1] - m_dry, rel=1e-12)


def test_check_totals_of_m0_and_the_design_variables(heuristic_ms):
    """Every response's totals w.r.t. m0, S_ref, F_vac and the engine scale against central differences of the
    whole model, in the driver's scaling: per design variable, |J - J_fd| / |J_fd| over all responses."""
    _, prob, _ = heuristic_ms
    data = prob.check_totals(wrt=list(DVS), method="fd", form="central", step=1e-6, step_calc="rel_avg",
                             driver_scaling=True, out_stream=None)
    for w in DVS:
        a = np.concatenate([np.ravel(d["J_fwd"]) for k, d in data.items() if k[1] == w])
        f = np.concatenate([np.ravel(d["J_fd"]) for k, d in data.items() if k[1] == w])
        assert np.linalg.norm(f) > 1.0, w  # each moves the trajectory
        assert np.linalg.norm(a - f) / np.linalg.norm(f) < 1e-6, w
    # the objective is m0 itself, and m0 moves the payload only through the first segment's mass (tied by the
    # link): dJ/dm0 = 1, dJ/d(anything else) = 0, dlink/dm0 = -1; in the driver's scaling, J and m0 both by
    # 10 t, the link by the mass's 100 kg defect reference
    assert data[("objective.J", M0_DV)]["J_fwd"][0, 0] == pytest.approx(1.0, rel=1e-12)
    assert data[("initial_state_link.m", M0_DV)]["J_fwd"][0, 0] == pytest.approx(-10e3 / 100.0, rel=1e-12)
    assert np.all(data[("objective.J", "vehicle_inputs.S_ref")]["J_fwd"] == 0.0)


def test_single_shooting_flies_from_m0_and_the_batch_equals_the_model():
    """Single shooting (AIDEA, the heuristic): m0 feeds the first phase's initial state; the batch evaluation
    with distinct m0 and designs gives the model's own responses candidate by candidate."""
    from mdo.study import strategies
    from mdo.transcription.guess import set_guess

    st = load(str(M0))
    prob, traj = st.build("single", driver=False)
    g = strategies.heuristic(st).guesses[0]
    set_guess(prob, traj, g)
    prob.final_setup()
    dvmeta = prob.model.get_design_vars(recurse=True, use_prom_ivc=True)
    assert M0_DV in dvmeta and "airbreathing.initial_states:m" not in dvmeta
    assert dvmeta[M0_DV]["lower"] == 150e3 and dvmeta[M0_DV]["upper"] == 260e3 and dvmeta[M0_DV]["ref"] == 10e3
    base = {k: np.atleast_2d(np.ravel(prob.get_val(k))) for k in dvmeta}
    points = [(247e3, 300.0, 4e6, 1.0), (210e3, 260.0, 5.5e6, 0.7), (175e3, 390.0, 3.2e6, 1.5)]
    names = (M0_DV, "vehicle_inputs.S_ref", "vehicle_inputs.F_vac", "vehicle_inputs.ab_scale")
    dv = {k: np.repeat(v, len(points), axis=0) for k, v in base.items()}
    for i, pt in enumerate(points):
        for k, v in zip(names, pt):
            dv[k][i] = v
    res = traj.evaluate_design_batch(dv)
    cons = prob.model.get_constraints(recurse=True, use_prom_ivc=True)
    assert "objective.payload" in cons and set(cons) <= set(res)
    payloads = []
    for i, pt in enumerate(points):
        for k, v in zip(names, pt):
            prob.set_val(k, v)
        prob.run_model()
        assert prob.get_val("airbreathing.propagate.path:states:m")[0] == pt[0]  # flown from m0
        assert prob.get_val("objective.J")[0] == pt[0] and res["objective.J"][i, 0] == pt[0]
        m_dry = _dry_mass(*pt[1:])
        payload = prob.get_val("rocket.propagate.x_final:m")[-1] - m_dry
        assert prob.get_val("objective.payload")[0] == pytest.approx(payload, rel=1e-12)
        assert res["objective.payload"][i, 0] == pytest.approx(payload, rel=1e-10)
        payloads.append(payload)
        for k, meta in cons.items():
            val = np.ravel(prob.get_val(meta["source"]))
            if meta.get("indices") is not None:
                val = val[meta["indices"].flat()]
            np.testing.assert_allclose(res[k][i], val, rtol=1e-9, atol=1e-6 * max(1.0, np.max(np.abs(val))),
                                       err_msg=k)
    assert len(set(np.round(payloads, 3))) == 3  # m0 and the design change what is flown


def test_a_random_point_keeps_its_own_m0():
    """The strategies hand the pipeline the guess's m0, not the study's initial value: a random point's m0 is the
    one drawn, and the multiple-shooting start built from it flies from it."""
    from mdo.study import strategies
    from mdo.transcription.guess import set_guess, single_to_multiple

    st = load(str(M0))
    g = strategies.random_point(st, seed=3).guesses[0]
    m0 = g["initial"]["m"]
    assert 150e3 <= m0 <= 260e3 and m0 != 247e3
    assert {k: v for k, v in g["initial"].items() if k != "m"} == {k: v for k, v in st.initial.items() if k != "m"}
    prob, traj = st.build("multiple", driver=False)
    start = single_to_multiple(traj, g)
    assert start["phases"]["airbreathing"]["states"]["m"][0] == m0
    set_guess(prob, traj, start)
    prob.run_model()
    assert prob.get_val(M0_DV)[0] == m0 and prob.get_val("initial_state_link.m")[0] == 0.0
    assert prob.get_val("objective.J")[0] == m0


def test_each_guess_records_the_m0_of_its_own_point():
    """A strategy that reads several points off one problem (AIDEA's clusters) gets each point's m0: the guess
    records it when it is taken, so a later point does not overwrite it."""
    from mdo.study.strategies import study_initial
    from mdo.transcription.guess import get_guess

    st = load(str(M0))
    prob, traj = st.build("single", driver=False)
    prob.set_val(M0_DV, 190e3)
    first = get_guess(prob, traj)
    prob.set_val(M0_DV, 230e3)
    second = get_guess(prob, traj)
    assert first["free_initial"] == {"m": 190e3} and second["free_initial"] == {"m": 230e3}
    assert study_initial(st, first) == dict(st.initial, m=190e3)
    assert "free_initial" not in get_guess(*load(str(CODESIGN)).build("single", driver=False))


def test_an_aidea_run_searches_m0_and_hands_each_cluster_its_own():
    from mdo.study import strategies
    from mdo.transcription.guess import set_guess

    st = load(str(M0))
    st.aidea.max_evals, st.aidea.n_c = 200, 2
    fg = strategies.aidea_run(st, seed=5, progress=False)
    assert fg.guesses
    prob, traj = st.build("single", driver=False)
    for g in fg.guesses:
        m0 = g["initial"]["m"]
        assert m0 == g["free_initial"]["m"] and 150e3 <= m0 <= 260e3 and m0 != 247e3
        set_guess(prob, traj, g)
        prob.run_model()
        assert prob.get_val("airbreathing.propagate.path:states:m")[0] == m0 and prob.get_val("objective.J")[0] == m0


def test_tables_report_m0_and_the_payload():
    """J = m0 is reported as it is (sign +1); the best solution's line gives its payload as well."""
    from mdo.study.runner import table_md

    sols = [{"id": "heuristic_1", "label": "heuristic", "certified": True, "objective_refined": 200563.6,
             "payload_refined": 1000.12}]
    summary = {"study": {"name": "ssto_codesign_m0", "objective": "m0", "objective_units": "kg",
                         "objective_reported_sign": 1.0},
               "strategies": {"heuristic": {"runs": 1, "planned": 1, "certified_runs": 1, "best_objective": 200563.6,
                                            "within_0.5%_of_strategy_best": 1, "evaluations": 10, "wall_s": 1.0}},
               "runs": [{"run": "heuristic", "strategy": "heuristic", "status": "ok", "seed": None, "evals": 10,
                         "wall_s": 1.0, "solutions": sols}],
               "best": dict(sols[0], strategy="heuristic", run="heuristic")}
    text = table_md(summary)
    assert "| 200563.6 | 200563.6 | 200563.6 |" in text and "m0 min (kg)" in text
    assert "Best certified solution: 200563.6 kg (heuristic run heuristic, heuristic); payload 1000.1 kg" in text
    assert "-200563.6" not in text and "-1000.1" not in text


# --- solves ----------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_minimum_m0_is_certified_and_its_dual_gives_back_the_payload(tmp_path):
    """Heuristic start, NLP, refinement, certification of the minimum-m0 study; then the dual problem as a second
    method: the fixed-m0 payload maximisation (ssto_codesign.yaml) with m0 set to the optimum m0*, started from
    the 247 t co-design optimum flown from m0* (a different point), gives back the required payload and the
    same design."""
    from mdo.study import pipeline, run
    from mdo.study.results import guess_from_json, read_json

    res = run(load(str(M0)), strategies=["heuristic"], out=str(tmp_path / "m0"), progress=False)
    sol = res["runs"][0]["solutions"][0]
    assert sol["certified"], sol.get("reasons")
    best = read_json(str(tmp_path / "m0" / "solutions" / "heuristic_1.json"))["solution"]
    m0 = best["initial"]["m"]
    d = best["design"]
    design = (d["S_ref"][0], d["F_vac"][0], d["ab_scale"][0])
    m_dry = _dry_mass(*design)
    assert best["vehicle"]["m_dry"][0] == pytest.approx(m_dry, rel=1e-12)
    assert 150e3 <= m0 < 247e3  # 1 t needs less than the 7.8 t the co-design carries from 247 t
    assert sol["objective_refined"] == pytest.approx(m0, rel=1e-12)
    # the certified payload: the refined final mass minus the design's dry mass, within 0.1 % of the 1 t required
    assert abs(sol["payload_refined"] - 1000.0) <= 1.0 and abs(sol["payload_nlp"] - 1000.0) <= 1e-3
    summary = read_json(str(tmp_path / "m0" / "summary.json"))
    assert summary["study"]["objective"] == "m0" and summary["study"]["objective_reported_sign"] == 1.0
    assert summary["best"]["objective_refined"] == pytest.approx(m0) and summary["best"]["payload_refined"] > 0
    table = (tmp_path / "m0" / "table.md").read_text()
    assert f"Best certified solution: {m0:.1f} kg" in table and f"payload {sol['payload_refined']:.1f} kg" in table

    # the dual: maximum payload at m0 = m0*
    dual = tmp_path / "dual.yaml"
    dual.write_text(f"extends: {CODESIGN}\nstudy: dual\nconstants:\n  m0: {m0!r} kg\n")
    st_dual = load(str(dual))
    assert st_dual.initial["m"] == m0 and st_dual.objective.initial_mass is None
    fixed = run(load(str(CODESIGN)), strategies=["heuristic"], out=str(tmp_path / "codesign"), progress=False)
    assert fixed["runs"][0]["certified"]
    start = guess_from_json(read_json(str(tmp_path / "codesign" / "solutions" / "heuristic_1.json"))["solution"])
    start["initial"]["m"] = m0
    r = pipeline.solve_guess(st_dual, start, reshoot=True, label="dual")
    assert r["certified"], r["reasons"]
    # within 0.5 % of the required payload: the NLP tolerance (1e-3 of the 1 t objective reference) plus the
    # fixed-step grid's error in the final mass (3.5 kg on the study's first grid)
    assert abs(r["payload_nlp"] - 1000.0) <= 5.0 and abs(r["payload_refined"] - 1000.0) <= 5.0
    dd = r["solution"]["design"]
    np.testing.assert_allclose([dd["S_ref"][0], dd["F_vac"][0], dd["ab_scale"][0]], design, rtol=2e-3)

"""Co-design (vehicle and trajectory optimised together): the vehicle group's sizing by hand, the study keys
and their bad-input messages, the vehicle feeding every phase (one connection each, in the N2's data), exact
totals for the design variables, batch evaluation equal to the OpenMDAO model, and a co-design solve whose
certified payload is at least the fixed design's."""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from disciplines.vehicle import A_CAPTURE_REF, EngineSizing, RocketSizing, SpaceplaneVehicle
from mdo.study import StudyError, load

ROOT = Path(__file__).resolve().parents[1]
CODESIGN = ROOT / "studies" / "ssto_codesign.yaml"
FIXED = ROOT / "studies" / "ssto_codesign_fixed.yaml"
G0 = 9.80665
DVS = ("vehicle_inputs.S_ref", "vehicle_inputs.F_vac", "vehicle_inputs.ab_scale")


def _dry_mass(S_ref, F_vac, scale):
    """The vehicle model of docs/physics.md by hand: 88 kg/m^2, T/W 60, 257 kg per kg/s, 4 t of systems."""
    return 88.0 * S_ref + F_vac / (60.0 * G0) + 257.0 * 50.0 * scale + 4000.0


# --- the vehicle group ---------------------------------------------------------------------------------
def test_vehicle_group_sizes_by_hand_and_its_partials_are_exact():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("v", SpaceplaneVehicle(), promotes=["*"])
    prob.setup(force_alloc_complex=True)
    prob.set_val("S_ref", 320.0)
    prob.set_val("F_vac", 5.0e6)
    prob.set_val("ab_scale", 1.3)
    prob.set_val("capture_ratio", 0.8)
    prob.run_model()
    assert prob.get_val("m_dry")[0] == pytest.approx(_dry_mass(320.0, 5.0e6, 1.3), rel=1e-14)
    assert prob.get_val("mdot_max")[0] == pytest.approx(65.0, rel=1e-14)
    assert prob.get_val("A_e")[0] == pytest.approx(7.0 * 5.0 / 4.0, rel=1e-14)  # 7 m^2 at 4 MN, in proportion
    assert prob.get_val("A_capture")[0] == pytest.approx(A_CAPTURE_REF * 1.3 * 0.8, rel=1e-14)
    # (rho V)_ref = mdot_max / (f_st A_c): scale cancels, a smaller intake raises it
    assert prob.get_val("rhov_ref")[0] == pytest.approx(40.0 / 0.8, rel=1e-13)
    data = prob.check_partials(method="cs", out_stream=None)
    for comp, d in data.items():
        for key, v in d.items():
            assert np.max(np.abs(v["J_fwd"] - v["J_fd"])) <= 1e-9 * max(1.0, np.max(np.abs(v["J_fd"]))), (comp, key)


def test_scale_one_engine_is_the_surrogates_default():
    """At scale 1 and the capture area scaled with it, the FMU gets the sabre preset's own parameters."""
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("e", EngineSizing(), promotes=["*"])
    prob.model.add_subsystem("r", RocketSizing(), promotes=["*"])
    prob.setup()
    prob.run_model()
    assert prob.get_val("rhov_ref")[0] == pytest.approx(40.0, rel=1e-15)
    assert prob.get_val("mdot_max")[0] == 50.0
    assert prob.get_val("A_e")[0] == pytest.approx(7.0, rel=1e-15)
    prob.set_val("ab_scale", 1.7)
    prob.run_model()
    assert prob.get_val("rhov_ref")[0] == pytest.approx(40.0, rel=1e-15)


# --- the study keys --------------------------------------------------------------------------------------
def _write(tmp_path, body: str) -> Path:
    path = tmp_path / "study.yaml"
    path.write_text(f"extends: {CODESIGN}\n" + textwrap.dedent(body))
    return path


def _line_of(path: Path, marker: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if marker in line)


BAD = [
    ("no_lower", """
     vehicle:
       design_variables:
         S_ref: {lower: null, upper: 400 m**2}   # MARK
     """, "vehicle.design_variables.S_ref.lower", "needs bounds: lower"),
    ("no_bounds", """
     vehicle:
       design_variables:
         capture_ratio: {}   # MARK
       parameters:
         capture_ratio: 1
     """, "vehicle.design_variables.capture_ratio.lower", "needs bounds"),
    ("reversed", """
     vehicle:
       design_variables:
         F_vac: {lower: 6 MN, upper: 3 MN}   # MARK
     """, "vehicle.design_variables.F_vac.upper", "lower < upper expected"),
    ("not_an_input", """
     vehicle:
       design_variables:
         S_rf: {lower: 1 m**2, upper: 2 m**2}   # MARK
     """, "vehicle.design_variables.S_rf", "did you mean 'S_ref'"),
    ("no_start", """
     vehicle:
       design_variables:
         capture_ratio: {lower: 0.5, upper: 2}   # MARK
     """, "vehicle.design_variables.capture_ratio", "has no start value"),
    ("start_outside", """
     vehicle:
       parameters:
         S_ref: 500 m**2   # MARK
     """, "vehicle.parameters.S_ref", "outside its bounds [250, 400] m**2"),
    ("sets_an_output", """
     vehicle:
       parameters:
         m_dry: 50 t   # MARK
     """, "vehicle.parameters.m_dry", "is an output of the vehicle group"),
    ("bad_units", """
     vehicle:
       design_variables:
         F_vac: {lower: 3 kg, upper: 6 MN}   # MARK
     """, "vehicle.design_variables.F_vac.lower", "N"),
    ("no_group", """
     vehicle:
       group: null
       design_variables:   # MARK
         S_ref: {lower: 250 m**2, upper: 400 m**2}
     """, "vehicle.design_variables", "a vehicle.group"),
    ("bad_group", """
     vehicle:
       group: disciplines.vehicle:NoSuchVehicle   # MARK
     """, "vehicle.group", "has no 'NoSuchVehicle'"),
    ("group_option", """
     vehicle:
       options: {mass_options: {tw_rocket: -1}}   # MARK
     """, "vehicle.options", "tw_rocket must be a finite positive number"),
    ("payload_minus", """
     objective:
       payload: {mass: rocket.m, minus: m_dyr}   # MARK
     """, "objective.payload.minus", "did you mean 'm_dry'"),
    ("payload_mass", """
     objective:
       payload: {mass: rocket.h, minus: m_dry}   # MARK
     """, "objective.payload.mass", "is not a state of phase 'rocket'"),
    ("payload_and_scale", """
     objective:
       scale: -1   # MARK
     """, "objective.scale", "exclude each other"),
]


@pytest.mark.parametrize("name,body,key,phrase", BAD, ids=[b[0] for b in BAD])
def test_bad_codesign_input_names_file_line_and_key(name, body, key, phrase, tmp_path):
    path = _write(tmp_path, body)
    with pytest.raises(StudyError) as info:
        load(str(path))
    err = info.value
    msg = str(err)
    assert err.key == key, msg
    assert phrase in msg, msg
    assert err.file == str(path) and err.line == _line_of(path, "MARK"), msg


def test_payload_objective_needs_a_vehicle_group(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(f"extends: {ROOT / 'studies' / 'ssto_ascent.yaml'}\n" + textwrap.dedent("""
        objective:
          phase: null
          name: null
          scale: null
          offset: null
          loc: null
          payload: {mass: rocket.m, minus: m_dry}   # MARK
        """))
    with pytest.raises(StudyError, match="a vehicle.group expected") as info:
        load(str(path))
    assert info.value.key == "objective.payload" and info.value.line == _line_of(path, "MARK")


def test_codesign_study_reads_what_feeds_each_phase():
    st = load(str(CODESIGN))
    vs = st.vehicle
    assert [d.name for d in vs.design_variables] == ["S_ref", "F_vac", "ab_scale"]
    assert vs.design_variables[1].lower == 3e6 and vs.design_variables[1].units == "N"
    assert st.phases["airbreathing"].parameters == ["S_ref", "mdot_max", "rhov_ref", "m_dry"]
    assert set(st.phases["rocket"].parameters) == {"S_ref", "F_vac", "Isp", "m_dry", "A_e"}
    assert vs.feeds == {"S_ref": "vehicle_inputs.S_ref", "F_vac": "vehicle_inputs.F_vac", "m_dry": "vehicle.m_dry",
                        "mdot_max": "vehicle.mdot_max", "rhov_ref": "vehicle.rhov_ref", "A_e": "vehicle.A_e"}
    assert st.objective.vehicle_terms == {"m_dry": 1.0} and st.objective.payload_lower == 0.0
    assert load(str(FIXED)).vehicle.design_variables == []


# --- the model -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def heuristic_ms():
    """The co-design NLP at the heuristic start (multiple shooting, zero defects)."""
    from mdo.study import strategies
    from mdo.transcription.guess import set_guess, single_to_multiple

    st = load(str(CODESIGN))
    prob, traj = st.build("multiple", driver=False)
    set_guess(prob, traj, single_to_multiple(traj, strategies.heuristic(st).guesses[0]))
    prob.run_model()
    return st, prob, traj


def test_the_vehicle_feeds_every_phase_one_connection_each(heuristic_ms):
    from openmdao.visualization.n2_viewer.n2_viewer import _get_viewer_data

    st, prob, traj = heuristic_ms
    conns = _get_viewer_data(prob)["connections_list"]
    src_of = {}
    for c in conns:
        src_of.setdefault(c["tgt"], set()).add(c["src"])
    for pn, ph in st.phases.items():
        for p in ph.parameters:
            srcs = src_of[f"{pn}.propagate.parameters:{p}"]
            assert len(srcs) == 1, (pn, p, srcs)
            src = srcs.pop()
            if p in st.vehicle.feeds:
                assert src.startswith(("vehicle.", "vehicle_inputs.")) and src.endswith(f".{p}"), (pn, p, src)
            else:
                assert src.startswith("_auto_ivc"), (pn, p, src)  # a constant: Isp
    # the values the phases fly with are the vehicle's
    m_dry = _dry_mass(300.0, 4e6, 1.0)
    for pn in st.phases:
        assert prob.get_val(f"{pn}.propagate.parameters:m_dry")[0] == pytest.approx(m_dry, rel=1e-14)
    assert prob.get_val("objective.payload")[0] == pytest.approx(
        prob.get_val("rocket.propagate.x_final:m")[-1] - m_dry, rel=1e-12)
    assert prob.get_val("objective.J")[0] == pytest.approx(-prob.get_val("objective.payload")[0], rel=1e-14)


def test_check_totals_of_the_design_variables(heuristic_ms):
    """Every response's totals w.r.t. S_ref, F_vac and the engine scale against central differences of the
    whole model, in the driver's scaling: per design variable, |J - J_fd| / |J_fd| over all responses."""
    _, prob, _ = heuristic_ms
    data = prob.check_totals(wrt=list(DVS), method="fd", form="central", step=1e-6, step_calc="rel_avg",
                             driver_scaling=True, out_stream=None)
    for w in DVS:
        a = np.concatenate([np.ravel(d["J_fwd"]) for k, d in data.items() if k[1] == w])
        f = np.concatenate([np.ravel(d["J_fd"]) for k, d in data.items() if k[1] == w])
        assert np.linalg.norm(f) > 1.0, w  # the design moves the trajectory
        assert np.linalg.norm(a - f) / np.linalg.norm(f) < 1e-6, w


def test_batch_evaluation_with_distinct_designs_equals_the_model():
    """AIDEA's batch path (one vehicle evaluation per design, the phases' parameters from it) gives the
    OpenMDAO model's own responses candidate by candidate."""
    from mdo.study import strategies

    st = load(str(CODESIGN))
    prob, traj = st.build("single", driver=False)
    g = strategies.heuristic(st).guesses[0]
    from mdo.transcription.guess import set_guess

    set_guess(prob, traj, g)
    prob.final_setup()
    dvmeta = prob.model.get_design_vars(recurse=True, use_prom_ivc=True)
    base = {k: np.atleast_2d(np.ravel(prob.get_val(k))) for k in dvmeta}
    designs = [(300.0, 4e6, 1.0), (260.0, 5.5e6, 0.7), (390.0, 3.2e6, 1.5)]
    dv = {k: np.repeat(v, len(designs), axis=0) for k, v in base.items()}
    for i, d in enumerate(designs):
        for k, v in zip(DVS, d):
            dv[k][i] = v
    res = traj.evaluate_design_batch(dv)
    cons = prob.model.get_constraints(recurse=True, use_prom_ivc=True)
    assert "objective.payload" in cons and set(cons) <= set(res)
    for i, d in enumerate(designs):
        for k, v in zip(DVS, d):
            prob.set_val(k, v)
        prob.run_model()
        assert res["objective.J"][i, 0] == pytest.approx(prob.get_val("objective.J")[0], rel=1e-10)
        assert res["objective.payload"][i, 0] == pytest.approx(prob.get_val("objective.payload")[0], rel=1e-10)
        for k, meta in cons.items():  # every constraint: path, final, bounds, payload
            val = np.ravel(prob.get_val(meta["source"]))
            if meta.get("indices") is not None:
                val = val[meta["indices"].flat()]
            np.testing.assert_allclose(res[k][i], val, rtol=1e-9, atol=1e-6 * max(1.0, np.max(np.abs(val))),
                                       err_msg=k)
        assert prob.get_val("vehicle.m_dry")[0] == pytest.approx(_dry_mass(*d), rel=1e-14)


def test_guess_json_keeps_the_design(heuristic_ms):
    from mdo.study.results import guess_from_json, jsonable
    from mdo.transcription.guess import get_guess

    _, prob, traj = heuristic_ms
    g = get_guess(prob, traj)
    assert set(g["design"]) == {"S_ref", "F_vac", "ab_scale"} and "m_dry" in g["vehicle"]
    back = guess_from_json(jsonable(g))
    assert back["design"]["F_vac"][0] == 4e6
    assert back["vehicle"]["m_dry"][0] == pytest.approx(_dry_mass(300.0, 4e6, 1.0), rel=1e-14)


# --- solves ----------------------------------------------------------------------------------------------
def test_codesign_payload_is_at_least_the_fixed_designs(tmp_path):
    """Heuristic start, NLP, refinement, certification of both studies: the co-design optimum carries at
    least the fixed design's payload, and each refined payload is its final mass minus its dry mass by hand."""
    from mdo.study import run

    out = {}
    for name, path in (("fixed", FIXED), ("codesign", CODESIGN)):
        st = load(str(path))
        res = run(st, strategies=["heuristic"], out=str(tmp_path / name), progress=False)
        run0 = res["runs"][0]
        assert run0["certified"], run0["solutions"][0].get("reasons")
        sol = run0["solutions"][0]
        out[name] = sol
    from mdo.study.results import read_json

    payload = {}
    for name in out:
        best = read_json(str(tmp_path / name / "solutions" / "heuristic_1.json"))["solution"]
        d = best["design"]
        if name == "fixed":
            assert d == {}
            design = (300.0, 4e6, 1.0)
        else:
            design = (d["S_ref"][0], d["F_vac"][0], d["ab_scale"][0])
            assert 250.0 - 1e-6 <= design[0] <= 400.0 + 1e-6 and 3e6 - 1 <= design[1] <= 6e6 + 1
        assert best["vehicle"]["m_dry"][0] == pytest.approx(_dry_mass(*design), rel=1e-12)
        payload[name] = -out[name]["objective_refined"]
    assert payload["fixed"] > 0.0
    assert payload["codesign"] >= payload["fixed"]


def test_engine_trade_study_reads_and_its_payload_subtracts_the_points_dry_mass():
    """trade_ab_engine.yaml: 4 x 4 points of (peak Isp, engine scale); each point's study feeds the engine
    scale through the vehicle group, and the payload figure of merit subtracts the vehicle's dry mass of the
    solution (not a constant parameter)."""
    from types import SimpleNamespace

    from mdo.study.trade import _figure_of_merit
    from mdo.study.trade_schema import point_study

    st = load(str(ROOT / "studies" / "trade_ab_engine.yaml"))
    tr = st.trade
    assert tr.names == ["isp_peak", "ab_scale"] and len(tr.points) == 16
    assert tr.figure_of_merit.minus == "m_dry" and tr.figure_of_merit.maximise
    pt = point_study(st, tr, (3500.0, 0.6), "p")
    assert pt.parameters["ab_scale"][0] == 0.6 and pt.parameters["isp_peak"] == (3500.0, "s")
    assert pt.vehicle.design_variables == [] and pt.vehicle.feeds["mdot_max"] == "vehicle.mdot_max"
    r = {"_report": SimpleNamespace(final_state={"rocket": {"m": 52000.0}}),
         "solution": {"vehicle": {"m_dry": np.array([_dry_mass(300.0, 4e6, 1.4)])}}}
    assert _figure_of_merit(tr, pt, r) == pytest.approx(52000.0 - _dry_mass(300.0, 4e6, 1.4), rel=1e-14)


def test_tables_report_the_payload_not_its_negative():
    """J = -payload is minimised; Table II, its best line and the objective label speak of the payload."""
    from mdo.study.runner import table_md

    sols = [{"id": "heuristic_1", "label": "heuristic", "certified": True, "objective_refined": -7817.5},
            {"id": "heuristic_2", "label": "heuristic", "certified": True, "objective_refined": -686.7}]
    summary = {"study": {"name": "ssto_codesign", "objective": "payload", "objective_units": "kg",
                         "objective_reported_sign": -1.0},
               "strategies": {"heuristic": {"runs": 1, "planned": 1, "certified_runs": 1, "best_objective": -7817.5,
                                            "within_0.5%_of_strategy_best": 1, "evaluations": 10, "wall_s": 1.0}},
               "runs": [{"run": "heuristic", "strategy": "heuristic", "status": "ok", "seed": None, "evals": 10,
                         "wall_s": 1.0, "solutions": sols}],
               "best": {"objective_refined": -7817.5, "strategy": "heuristic", "run": "heuristic",
                        "label": "heuristic"}}
    text = table_md(summary)
    assert "| 686.7 | 4252.1 | 7817.5 |" in text  # the payload's min / mean / max
    assert "best 7817.5 kg" in text and "Best certified solution: 7817.5 kg" in text
    assert "-7817.5" not in text and "-686.7" not in text
    study = load(CODESIGN)
    assert study.objective.label == "payload" and study.objective.reported(-7817.5) == 7817.5


def test_within_half_a_percent_of_the_best_holds_for_negative_objectives():
    from mdo.study.runner import within_half_percent

    assert within_half_percent(196264.4, 196251.9) and not within_half_percent(197300.0, 196251.9)
    # J = -payload: 7800 kg is within 0.5 % of 7817.5 kg, 7700 kg is not; the best is within of itself
    assert within_half_percent(-7800.0, -7817.5) and not within_half_percent(-7700.0, -7817.5)
    assert within_half_percent(-7817.5, -7817.5)

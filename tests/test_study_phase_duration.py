"""The study format's `duration` key of a phase (its total duration, Phase.set_time_options): the
Trajectory it builds carries the constraint, and bad values are errors that name the key."""
from pathlib import Path

import numpy as np
import pytest

from mdo.study import StudyError, load
from mdo.study.build import build_problem

STUDY = Path(__file__).resolve().parent / "studies" / "brachistochrone.yaml"
SEG = "    segment_duration: {lower: 0.05 s, upper: 2 s, ref: 1 s}\n"


def _study(tmp_path, line):
    text = STUDY.read_text()
    assert SEG in text
    path = tmp_path / "study.yaml"
    path.write_text(text.replace(SEG, SEG + line))
    return path


@pytest.mark.parametrize("line, want", [
    ("    duration: {lower: 2.2 s, upper: 3 min, ref: 2 s}\n", dict(lower=2.2, upper=180.0, ref=2.0)),
    ("    duration: {equals: 2500 ms}\n", dict(equals=2.5, ref=4.0)),  # ref: 4 segments x ref 1 s
])
def test_a_phase_duration_in_a_study_is_a_linear_constraint(tmp_path, line, want):
    prob, traj = build_problem(load(_study(tmp_path, line)), "multiple", driver=False)
    prob.final_setup()
    con = prob.model.get_constraints()["p0.duration"]
    assert con["linear"]
    assert con["ref"] == pytest.approx(want.pop("ref"))
    for k, v in want.items():
        assert con[k] == pytest.approx(v)
    prob.set_val("p0.design.t_duration", [0.5, 0.6, 0.7, 0.8])
    prob.run_model()
    assert prob.get_val("p0.time.duration")[0] == pytest.approx(2.6)


def test_without_the_key_the_study_has_no_phase_duration(tmp_path):
    study = load(STUDY)
    assert study.phases["p0"].phase_duration is None
    prob, _ = build_problem(study, "multiple", driver=False)
    prob.final_setup()
    assert "p0.duration" not in prob.model.get_constraints()


@pytest.mark.parametrize("line, key, phrase", [
    ("    duration: {lower: 3 s, upper: 2 s}\n", "phases.p0.duration.lower", "lower bound 3 s exceeds upper bound 2 s"),
    ("    duration: {equals: 2 s, lower: 1 s}\n", "phases.p0.duration.equals", "equals or lower/upper expected"),
    ("    duration: {ref: 2 s}\n", "phases.p0.duration", "lower, upper or equals expected"),
    ("    duration: {lower: -1 s}\n", "phases.p0.duration.lower", "> 0"),
    ("    duration: {upper: 2 m}\n", "phases.p0.duration.upper", "units 'm' cannot be converted to 's'"),
    ("    duration: {uper: 2 s}\n", "phases.p0.duration.uper", "did you mean 'upper'?"),
])
def test_bad_phase_durations_name_the_key(tmp_path, line, key, phrase):
    with pytest.raises(StudyError) as info:
        load(_study(tmp_path, line))
    assert info.value.key == key, str(info.value)
    assert phrase in str(info.value)

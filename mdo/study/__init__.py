"""Studies: a YAML file -> a validated `Study` -> OpenMDAO problems -> first guesses (heuristic, AIDEA,
random) -> NLP, refinement and certification -> a results directory with tables, figures and the N2.

    study = mdo.study.load("studies/ssto_ascent.yaml")
    prob, traj = study.build("multiple")          # an ordinary OpenMDAO Problem and Trajectory group
    summary = mdo.study.run(study, strategies=["heuristic"])
"""
from __future__ import annotations

from mdo.study.schema import load
from mdo.study.spec import Study
from mdo.study.yamlio import StudyError


def run(study: Study, **kwargs) -> dict:
    """Run the study (see mdo.study.runner.run_study for the keywords); returns the summary."""
    from mdo.study.runner import run_study

    return run_study(study, **kwargs)


__all__ = ["load", "run", "Study", "StudyError"]

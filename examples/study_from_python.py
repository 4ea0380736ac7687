"""A YAML study used from Python (docs/tutorial.md, part 3).

1. `mdo.study.load` reads and validates the study; `study.build(mode)` gives an ordinary OpenMDAO
   Problem and the Trajectory group in it, which a script may drive itself.
2. A strategy (here the heuristic) gives a first guess; the pipeline converges and certifies it.
3. `mdo.study.run` runs a strategy as `mdo run` does, into a results directory (a temporary one here).

Run from the repository root:  .venv/bin/python examples/study_from_python.py
"""
import json
import os
import tempfile
import warnings

from openmdao.utils.om_warnings import OpenMDAOWarning

import mdo.study
from mdo.study import pipeline, strategies
from mdo.transcription.guess import set_guess, single_to_multiple

warnings.filterwarnings("ignore", category=OpenMDAOWarning)  # OpenMDAO's notices about its internals
# OpenMDAO keeps its own files (derivative colouring) in its work directory: a temporary one here
tmp = tempfile.TemporaryDirectory()
os.environ["OPENMDAO_WORKDIR"] = tmp.name

here = os.path.dirname(os.path.abspath(__file__))
study = mdo.study.load(os.path.join(here, "brachistochrone.yaml"))
print(f"study {study.name}: strategies {study.strategies}, phases {list(study.phases)}")

# 1. the problem and the trajectory, in multiple shooting with the study's gradient driver
prob, traj = study.build("multiple")
print(f"design variables: {sorted(prob.model.get_design_vars())}")

# 2. the heuristic first guess (a guess dict), then the NLP run by hand ...
first = strategies.heuristic(study)
set_guess(prob, traj, single_to_multiple(traj, first.guesses[0]))
prob.run_driver()
print(f"NLP by hand: {float(prob.get_val('objective.J')[0]):.5f} s")
prob.cleanup()

# ... or by the pipeline: NLP, refinement, certification (with grid growth when needed)
solved = pipeline.solve_guess(study, first.guesses[0], label="heuristic")
print(f"pipeline: certified {solved['certified']}, refined time {solved['objective_refined']:.5f} s")

# 3. a whole strategy, as `mdo run --strategy heuristic` does, into a temporary results directory
out = os.path.join(tmp.name, "results")
summary = mdo.study.run(study, strategies=["heuristic"], out=out, progress=False)
best = summary["best"]
print(f"run: best {best['objective_refined']:.5f} s from the {best['strategy']}; "
      f"files: {', '.join(sorted(os.listdir(out)))}")
with open(os.path.join(out, "summary.json")) as fh:
    assert json.load(fh)["complete"]
tmp.cleanup()

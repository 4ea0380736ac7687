"""An FMU as an OpenMDAO component (docs/fmu-interface.md).

The platform's engine-surrogate FMU (FMI 3, arrays of N nodes) evaluated at three nodes: one
variable renamed and read in km, one parameter given a start value, one tunable parameter made an
OpenMDAO input, partials from the FMU's directional derivatives checked against finite differences.

Run from the repository root:  .venv/bin/python examples/fmu_component.py
"""
import tempfile
import warnings

import numpy as np
import openmdao.api as om
from openmdao.utils.om_warnings import OpenMDAOWarning

from mdo.fmu import FMUComponent
from mdo.fmu.build import engine_fmu_path

warnings.filterwarnings("ignore", category=OpenMDAOWarning)  # OpenMDAO's notices about its internals

fmu = engine_fmu_path("3.0")          # fmus/engine_surrogate.fmu (built by `mdo fmu build` if needed)

workdir = tempfile.TemporaryDirectory()  # OpenMDAO's own files go here
prob = om.Problem(reports=False, work_dir=workdir.name)
prob.model.add_subsystem("engine", FMUComponent(
    fmu=str(fmu), num_nodes=3,
    variables={"altitude": {"name": "h", "units": "km"}, "fuel_flow": "mdot"},  # FMU name -> OpenMDAO side
    parameters={"mdot_max": 60.0},         # a start value for an FMU parameter (kg/s)
    parameter_inputs=["isp_peak"]))        # a tunable FMU parameter as an OpenMDAO input of shape (1,)
prob.setup(force_alloc_complex=False)
prob.set_val("engine.h", [5.0, 15.0, 25.0])          # km, converted to the FMU's metres
prob.set_val("engine.mach", [1.25, 3.0, 5.0])
prob.set_val("engine.throttle", [1.0, 1.0, 0.9])
prob.set_val("engine.isp_peak", 4000.0)
prob.run_model()

for name, units in (("thrust", "kN"), ("mdot", "kg/s"), ("isp", "s")):
    print(f"{name:7s}", np.round(prob.get_val(f"engine.{name}", units=units), 2), units)

data = prob.check_partials(out_stream=None, method="fd", form="central")["engine"]
worst = max(np.linalg.norm(d["J_fwd"] - d["J_fd"]) / np.linalg.norm(d["J_fd"]) for d in data.values())
print(f"{len(data)} partials; largest relative difference to central differences: {worst:.1e}")
prob.cleanup()                        # frees the FMU instance and deletes its unzip folder
workdir.cleanup()

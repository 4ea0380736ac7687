"""Any FMI 2/3 FMU as an OpenMDAO component, in fmpy's layers.

- `description`: the file and its modelDescription (archive checks, variables, units, flags),
  with `checks` (cross-checks of the XML before fmpy reads it);
- `instance`: one instance's life cycle (`unzip` folders, `binary` check before dlopen);
- `calls`: the raw set/step/get/derivative calls of an evaluation;
- `derivatives` and `colouring`: the component's partials;
- `fast`: the generated fast compute (removable);
- `component`: `FMUComponent`;
- `build`: FMUs built from C sources (`mdo fmu build`).
"""
from mdo.errors import FMUError
from mdo.fmu.component import FMUComponent
from mdo.fmu.description import (SUPPORTED_VERSIONS, Variable, check_fmu_file, describe_fmu,
                                  read_model_description, unknown_name_error, variables_of)
from mdo.fmu.instance import FMUInstance
from mdo.fmu.status import FMUEvaluationError, FMUOutputError
from mdo.fmu.unzip import sweep_stale_dirs

__all__ = ["FMUComponent", "FMUInstance", "FMUError", "FMUOutputError", "FMUEvaluationError", "Variable",
           "SUPPORTED_VERSIONS", "check_fmu_file", "describe_fmu", "read_model_description",
           "unknown_name_error", "variables_of", "sweep_stale_dirs"]

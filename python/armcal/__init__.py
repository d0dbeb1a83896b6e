"""armcal: calibration of systems of two or more robot arms.

A thin binding of the armcal Rust library (the functions the ``armcal`` program calls):

- :func:`load_scenario` reads a TOML scenario (errors: :class:`ScenarioError`, with file,
  line and key);
- :meth:`Scenario.simulate`, :meth:`Scenario.calibrate` and :meth:`Scenario.run` do what
  ``armcal simulate``, ``calibrate`` and ``run`` do; :class:`Data` holds the joint angles as
  numpy arrays (also from a CSV, :meth:`Data.from_csv`, or from arrays,
  :meth:`Data.from_arrays`);
- :class:`Result` gives the calibrated transforms as numpy 4×4 ``parent_from_child``
  matrices, the verdict, the unobservable directions and the CLI's JSON (:meth:`Result.to_json`);
- :func:`handeye` solves AX = XB / AX = YB from pose pairs given as (n, 4, 4) arrays;
- :func:`study` runs a Monte Carlo comparison study and returns its summary.

See ``docs/python.md`` in the repository.
"""

from ._armcal import (
    ArmcalError,
    CalibrationError,
    Data,
    DataError,
    HandEyeError,
    HandEyeResult,
    Result,
    Run,
    Scenario,
    ScenarioError,
    StudyError,
    __version__,
    handeye,
    load_scenario,
    study,
)

__all__ = [
    "ArmcalError",
    "CalibrationError",
    "Data",
    "DataError",
    "HandEyeError",
    "HandEyeResult",
    "Result",
    "Run",
    "Scenario",
    "ScenarioError",
    "StudyError",
    "__version__",
    "handeye",
    "load_scenario",
    "study",
]

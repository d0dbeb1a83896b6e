"""Type stubs of the armcal Python binding (the native module ``armcal._armcal``)."""

from __future__ import annotations

import os
import pathlib
from typing import Any, Literal, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, "os.PathLike[str]"]
_Matrix = npt.NDArray[np.float64]
"""A 4×4 homogeneous transform ``parent_from_child``."""

class ArmcalError(Exception):
    """Base class of every error armcal raises; the message is the library's."""

class ScenarioError(ArmcalError):
    """A scenario file that cannot be read or built (file, line and key in the message)."""

class DataError(ArmcalError):
    """A data file or data arrays that cannot be read (line or row, and column)."""

class CalibrationError(ArmcalError):
    """A simulation or solve that failed, or an unknown solver."""

class HandEyeError(ArmcalError):
    """Hand-eye calibration from pose pairs failed (bad poses, degenerate motions)."""

class StudyError(ArmcalError):
    """A comparison study that could not run or write its files."""

def load_scenario(path: _Path) -> Scenario:
    """Loads a scenario file through armcal's default registry (every plugin).

    Raises :class:`ScenarioError` with the library's message (``file:line:column: key ...``).
    """

class Scenario:
    """A loaded, validated scenario (the system, its constraint blocks, solvers, simulation)."""

    @property
    def name(self) -> str: ...
    @property
    def path(self) -> pathlib.Path:
        """The scenario file."""
    @property
    def length_unit(self) -> Literal["mm", "m"]:
        """The unit of every transform's translation (the file's ``[units] length``)."""
    @property
    def robots(self) -> list[str]: ...
    @property
    def dof(self) -> dict[str, int]:
        """Robot → number of joints (its CSV columns ``<robot>.q1`` …)."""
    @property
    def blocks(self) -> list[str]:
        """The constraint blocks' names, in scenario order."""
    @property
    def measurement_columns(self) -> list[str]:
        """The blocks' measurement columns besides the joints (SI units)."""
    @property
    def columns(self) -> list[str]:
        """The columns of a measurement CSV of this scenario."""
    @property
    def unknowns(self) -> dict[str, str]:
        """Unknown frame → parent frame."""
    @property
    def nominal(self) -> dict[str, _Matrix]:
        """Unknown frame → nominal 4×4 ``parent_from_child`` (length unit)."""
    @property
    def solvers(self) -> list[str]:
        """The labels of the scenario's ``[[solvers]]`` (the first is the default)."""
    @property
    def seed(self) -> Optional[int]:
        """The ``[simulation] seed``, or None without a ``[simulation]`` table."""
    def simulate(self, seed: Optional[int] = None) -> Data:
        """The scenario's simulation, as ``armcal simulate`` (measurements, validation set,
        truth), drawn from ``seed`` (default: the scenario's)."""
    def calibrate(
        self,
        data: Union[Data, _Path],
        solver: Optional[str] = None,
        validation: Optional[Union[Data, _Path]] = None,
    ) -> Result:
        """Calibrates from ``data`` (a :class:`Data` or a measurement CSV path) with ``solver``
        (a registered name or a ``[[solvers]]`` label; default the scenario's first), as
        ``armcal calibrate``. ``validation`` defaults to the data's own validation set."""
    def run(self, seed: Optional[int] = None, solver: Optional[str] = None) -> Run:
        """Simulates (or reads ``[data]``), calibrates with every listed solver (or only
        ``solver``) and validates, as ``armcal run``."""

class Data:
    """Measurement rows: joint angles per robot and stop, each row's block and virtual
    constraint, the blocks' measurement columns; simulated data carry a validation set and
    the truth."""

    @staticmethod
    def from_csv(scenario: Scenario, path: _Path, validation: Optional[_Path] = None) -> Data:
        """Reads a measurement CSV, with the checks and messages of ``armcal calibrate``."""
    @staticmethod
    def from_arrays(
        scenario: Scenario,
        joints: Mapping[str, npt.ArrayLike],
        line: npt.ArrayLike,
        block: Optional[Union[str, Sequence[str]]] = None,
        measurements: Optional[Mapping[str, npt.ArrayLike]] = None,
        validation: Optional[Data] = None,
    ) -> Data:
        """Data from arrays, read as the CSV of these columns would be (same checks and
        messages; a message's ``row`` is 0-based).

        ``joints``: robot → (n, dof) radians (metres for prismatic joints), NaN or a robot
        left out for empty cells; ``line``: n integer virtual-constraint ids; ``block``: one
        name or n names; ``measurements``: column → n values (SI).
        """
    def __len__(self) -> int: ...
    @property
    def joints(self) -> dict[str, npt.NDArray[np.float64]]:
        """Robot → (n, dof) joint values, NaN where the row has none."""
    @property
    def line(self) -> npt.NDArray[np.uint32]:
        """Each row's virtual-constraint id (within its block)."""
    @property
    def block(self) -> list[str]:
        """Each row's block name."""
    @property
    def measurements(self) -> dict[str, npt.NDArray[np.float64]]:
        """Measurement column → n values (SI), NaN in rows of blocks without it."""
    @property
    def validation(self) -> Optional[Data]:
        """The validation set, if any."""
    @property
    def truth(self) -> Optional[dict[str, _Matrix]]:
        """A simulation's true transforms (as ``truth.json``, length unit); None if logged."""
    def truth_json(self) -> Optional[str]:
        """``truth.json`` as ``armcal simulate`` writes it; None for logged data."""
    @property
    def seed(self) -> Optional[int]: ...
    @property
    def rejected(self) -> Optional[int]:
        """Candidate poses the simulation rejected."""
    @property
    def source(self) -> Optional[pathlib.Path]:
        """The file the rows came from (``"<arrays>"`` for :meth:`from_arrays`)."""
    def to_csv(self, path: _Path) -> None:
        """Writes the rows as a measurement CSV (read back exactly)."""

class Result:
    """A calibration: the solver's report, the verdict and the validation."""

    @property
    def solver(self) -> str: ...
    @property
    def transforms(self) -> dict[str, _Matrix]:
        """Unknown frame → 4×4 ``parent_from_child`` (length unit), as the JSON's ``transforms``."""
    @property
    def parents(self) -> dict[str, str]: ...
    @property
    def sigma(self) -> dict[str, dict[str, npt.NDArray[np.float64]]]:
        """Frame → ``{"rot_deg": (3,), "pos_mm": (3,)}`` standard deviations (own frame), NaN
        where not estimated; empty for solvers without a covariance (``zhu2019``)."""
    @property
    def standard_deviations(self) -> list[tuple[str, float]]:
        """Every estimated coordinate's standard deviation by name, SI units."""
    @property
    def status(self) -> Literal[
        "converged", "inconsistent", "max_iterations", "diverged", "numerically_singular"
    ]: ...
    @property
    def converged(self) -> bool: ...
    @property
    def verdict(self) -> dict[str, Any]:
        """``kind`` (trustworthy, weakly_determined, inconsistent_data, suboptimal, failed),
        ``summary``, ``chi_square``, ``condition_number``, ``weak``, ``worst_rows``, …"""
    @property
    def unobservable(self) -> list[dict[str, Any]]:
        """Directions the data cannot determine: ``parameter``, ``description``, ``direction``."""
    @property
    def residual_rms(self) -> Optional[float]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def mismatch(self) -> Optional[dict[str, Any]]:
        """Validation mismatch before/after (mean, max; length unit)."""
    @property
    def truth_errors(self) -> Optional[dict[str, dict[str, Any]]]:
        """Errors against a simulation's truth (``rot_deg``, ``pos_mm``, ``axis_deg``,
        ``perp_mm``); None for logged data."""
    def report(self) -> dict[str, Any]:
        """The JSON report as a dict."""
    def to_json(self, timings: bool = True) -> str:
        """The JSON ``armcal calibrate --json`` writes."""

class Run:
    """A run: the data and one :class:`Result` per solver, as ``armcal run``."""

    @property
    def data(self) -> Data: ...
    @property
    def results(self) -> list[Result]: ...
    def report(self) -> dict[str, Any]: ...
    def to_json(self, timings: bool = True) -> str:
        """The JSON ``armcal run --json`` writes (``comparison`` with several solvers)."""

class HandEyeResult:
    """The outcome of :func:`handeye`."""

    @property
    def transforms(self) -> dict[str, _Matrix]:
        """``camera`` (and ``target`` for axyb) → 4×4 ``parent_from_child`` in the input unit."""
    @property
    def parents(self) -> dict[str, str]: ...
    @property
    def method(self) -> str: ...
    @property
    def status(self) -> str: ...
    @property
    def converged(self) -> bool: ...
    @property
    def verdict(self) -> dict[str, str]: ...
    @property
    def misfit(self) -> dict[str, Any]: ...
    @property
    def hint(self) -> Optional[str]: ...
    @property
    def sigma(self) -> Optional[dict[str, dict[str, list[float]]]]:
        """``lm`` only: per frame ``rot_deg`` and ``pos_mm`` standard deviations."""
    def report(self) -> dict[str, Any]: ...

def handeye(
    robot: npt.ArrayLike,
    camera: npt.ArrayLike,
    problem: Literal["axxb", "axyb"] = "axxb",
    method: Optional[Literal["tsai", "park", "daniilidis", "shah", "li", "lm"]] = None,
    eye_to_hand: bool = False,
    loss: Literal["trivial", "huber", "cauchy"] = "trivial",
    loss_scale: float = 5.0,
    unit: Literal["mm", "m"] = "mm",
) -> HandEyeResult:
    """Hand-eye calibration from pose pairs, as ``armcal handeye``: ``robot`` (n, 4, 4)
    ``T_base_gripper``, ``camera`` (n, 4, 4) ``T_camera_target``, translations in ``unit``."""

def study(
    path: _Path,
    trials: int,
    noise: Optional[Sequence[float]] = None,
    solvers: Optional[Sequence[str]] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    out: Optional[_Path] = None,
) -> dict[str, Any]:
    """A Monte Carlo comparison study (``armcal study``): its summary (``summary.json``);
    with ``out``, the study's files are written there too."""

"""bvtheory: dynamical-systems analysis of Braitenberg vehicle 3a.

The vehicle is written once, symbolically (:mod:`bvtheory.model`); NumPy and CasADi code is
generated from it. See the README for a tour.

>>> import bvtheory as bv
>>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
>>> bv.simulate(veh, [3.0, 0.0, 3.0], t_final=1.0).poses.shape
(21, 3)
"""

from typing import TYPE_CHECKING, Any

from .connection import (
    CONNECTIONS,
    RBF,
    Connection,
    ExprConnection,
    Linear,
    Monotone,
    connection_from_dict,
    linear,
    load_connection,
    monotone,
    monotone_for,
    register_connection,
)
from .integrate import METHODS, PAPER_DT, NonFiniteTrajectoryError, Trajectory, simulate
from .mlp import MLP  # registers the "mlp" type and the .npz reader
from .model import MODELS, Model, continuous, derive_continuous, model_of, two_sensor
from .sampling import sample_start_poses, source_direction
from .stimulus import STIMULI, Stimulus, get_stimulus, inverse_distance, inverse_square
from .tabulated import Tabulated  # registers the "table" type and its file readers (CSV, NPY)
from .vehicle import DEFAULT_D, DEFAULT_DELTA, Vehicle

if TYPE_CHECKING:  # lazy names imported by learn/, typed for mypy (PEP 562 hides them)
    from ._crossings import zero_crossing as zero_crossing
    from ._repair import repair as repair

__version__ = "0.1.0"

#: Public names of the analysis, noise and performance modules, imported on first use (PEP 562)
#: so that ``import bvtheory`` stays cheap: name -> module. The implementation modules of
#: attractor, equilibria and basins are private (``_attractor``...), so no function shadows a module.
_LAZY = {
    "attractor": "_attractor", "Attractor": "_attractor", "zero_crossing": "_crossings",
    "equilibria": "_equilibria", "Equilibrium": "_equilibria",
    "local_stability": "stability", "LocalStability": "stability",
    "basins": "_basins", "Basins": "_basins",
    "check": "checks", "CheckReport": "checks",
    "SensorNoise": "noise",
    "prove_basin": "_pose_proof", "BasinProof": "_basin_proof",
    "verify_certificate": "certificates._entry", "CertificateCheck": "certificates._result",
    "repair": "_repair", "Repair": "_repair",
}


def __getattr__(name: str) -> Any:  # Any: the lazy public names, typed where they are defined
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "CONNECTIONS", "DEFAULT_D", "DEFAULT_DELTA", "METHODS", "MODELS", "PAPER_DT", "RBF", "STIMULI",
    "Connection", "ExprConnection", "Linear", "Model", "Monotone", "NonFiniteTrajectoryError", "Stimulus",
    "monotone", "monotone_for",
    "Trajectory", "Vehicle", "connection_from_dict", "continuous", "derive_continuous",
    "get_stimulus", "inverse_distance", "inverse_square", "linear", "load_connection",
    "sample_start_poses", "source_direction",
    "model_of", "register_connection", "simulate", "two_sensor", *_LAZY,
    "MLP", "Tabulated",
]

# Issue 16: the errors of requests that cannot fit and of a failing integrator.
from .integrate import IntegrationError, ResourceLimitError  # noqa: E402

__all__ += ["IntegrationError", "ResourceLimitError"]

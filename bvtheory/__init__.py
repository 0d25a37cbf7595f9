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
    monotone,
    monotone_for,
    register_connection,
)
from .integrate import (
    METHODS,
    PAPER_DT,
    IntegrationError,
    NonFiniteTrajectoryError,
    ResourceLimitError,
    Trajectory,
    simulate,
)
from .mlp import MLP  # registers the "mlp" type and the .npz reader
from .model import MODELS, Model, continuous, derive_continuous, model_of, two_sensor
from .network import NetworkPolicy, read_onnx, read_sb3  # registers the "network" policy, MLP JSON of 2 x 2, ONNX files
from .policy import ExprPolicy, Policy, Wiring, load_controller, policy_from_dict, wiring
from .sampling import sample_start_poses, source_direction
from .stimulus import STIMULI, Stimulus, get_stimulus, inverse_distance, inverse_square
from .tabulated import Tabulated  # registers the "table" type and its file readers (CSV, NPY)
from .vehicle import DEFAULT_D, DEFAULT_DELTA, Vehicle

#: Reads any controller file, a connection F(s) or a policy (:func:`bvtheory.policy.load_controller`).
load_connection = load_controller

if TYPE_CHECKING:  # the lazy names, typed for mypy and IDEs (at run time __getattr__ loads them)
    __version__: str
    from ._attractor import Attractor as Attractor
    from ._attractor import attractor as attractor
    from ._basins import Basins as Basins
    from ._basins import basins as basins
    from ._crossings import zero_crossing as zero_crossing
    from ._equilibria import Equilibrium as Equilibrium
    from ._equilibria import equilibria as equilibria
    from ._repair import Repair as Repair
    from ._repair import repair as repair
    from ._stability_map import StabilityMap as StabilityMap
    from ._stability_map import proved_stability_map as proved_stability_map
    from .certificates import CertificateCheck as CertificateCheck
    from .certificates import verify_certificate as verify_certificate
    from .checks import CheckReport as CheckReport
    from .checks import check as check
    from .noise import SensorNoise as SensorNoise
    from .proofs import BasinProof as BasinProof
    from .proofs import prove_basin as prove_basin
    from .stability import LocalStability as LocalStability
    from .stability import local_stability as local_stability


def _version() -> str:
    """The installed distribution's version; from a source tree that is not installed, pyproject.toml's."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("bvtheory")
    except PackageNotFoundError:
        import re
        from pathlib import Path

        toml = Path(__file__).resolve().parents[1] / "pyproject.toml"
        found = re.search(r'^version\s*=\s*"([^"]+)"', toml.read_text(), re.M) if toml.is_file() else None
        return found.group(1) if found else "0+unknown"


#: Public names of the analysis, noise and proof modules, imported on first use (PEP 562) so that
#: ``import bvtheory`` stays cheap: name -> module. The implementation modules of attractor,
#: equilibria and basins are private (``_attractor``...), so no function shadows a module.
_LAZY = {
    "attractor": "_attractor", "Attractor": "_attractor", "zero_crossing": "_crossings",
    "equilibria": "_equilibria", "Equilibrium": "_equilibria",
    "local_stability": "stability", "LocalStability": "stability",
    "basins": "_basins", "Basins": "_basins",
    "check": "checks", "CheckReport": "checks",
    "SensorNoise": "noise",
    "prove_basin": "proofs", "BasinProof": "proofs",
    "proved_stability_map": "_stability_map", "StabilityMap": "_stability_map",
    "verify_certificate": "certificates", "CertificateCheck": "certificates",
    "repair": "_repair", "Repair": "_repair",
}


def __getattr__(name: str) -> Any:  # Any: the lazy public names, typed where they are defined
    if name == "__version__":  # read on first use: importlib.metadata costs tens of ms at import
        globals()["__version__"] = value = _version()
        return value
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's attributes and every public name, the lazy ones included (tab completion, IDEs)."""
    return sorted(set(globals()) | set(__all__) | {"__version__"})


__all__ = [
    "CONNECTIONS", "DEFAULT_D", "DEFAULT_DELTA", "METHODS", "MODELS", "PAPER_DT", "RBF", "STIMULI",
    "Connection", "ExprConnection", "IntegrationError", "Linear", "MLP", "Model", "Monotone",
    "NonFiniteTrajectoryError", "ResourceLimitError", "Stimulus", "Tabulated", "Trajectory", "Vehicle",
    "connection_from_dict", "continuous", "derive_continuous", "get_stimulus", "inverse_distance",
    "inverse_square", "linear", "load_connection", "load_controller", "Policy", "Wiring", "ExprPolicy",
    "NetworkPolicy", "read_onnx", "read_sb3", "policy_from_dict", "wiring", "model_of", "monotone", "monotone_for",
    "register_connection",
    "sample_start_poses", "simulate", "source_direction", "two_sensor", *_LAZY,
]

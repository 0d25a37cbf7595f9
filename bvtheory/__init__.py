"""bvtheory: dynamical-systems analysis of Braitenberg vehicle 3a.

The vehicle is written once, symbolically (:mod:`bvtheory.model`); NumPy and CasADi code is
generated from it. See the README for a tour.

>>> import bvtheory as bv
>>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
>>> bv.simulate(veh, [3.0, 0.0, 3.0], t_final=1.0).poses.shape
(21, 3)
"""

from .connection import (
    CONNECTIONS,
    RBF,
    Connection,
    ExprConnection,
    Linear,
    connection_from_dict,
    linear,
    load_connection,
    register_connection,
)
from .integrate import METHODS, PAPER_DT, NonFiniteTrajectoryError, Trajectory, simulate
from .model import MODELS, Model, continuous, derive_continuous, model_of, two_sensor
from .sampling import sample_start_poses, source_direction
from .stimulus import STIMULI, Stimulus, get_stimulus, inverse_distance, inverse_square
from .vehicle import DEFAULT_D, DEFAULT_DELTA, Vehicle

__version__ = "0.1.0"

__all__ = [
    "CONNECTIONS", "DEFAULT_D", "DEFAULT_DELTA", "METHODS", "MODELS", "PAPER_DT", "RBF", "STIMULI",
    "Connection", "ExprConnection", "Linear", "Model", "NonFiniteTrajectoryError", "Stimulus",
    "Trajectory", "Vehicle", "connection_from_dict", "continuous", "derive_continuous",
    "get_stimulus", "inverse_distance", "inverse_square", "linear", "load_connection",
    "sample_start_poses", "source_direction",
    "model_of", "register_connection", "simulate", "two_sensor",
]

"""bvtheory.vehicle: the parameter vector, the geometry's validation, the JSON round trip."""

import json

import numpy as np
import pytest

import bvtheory as bv


def test_params_are_delta_d_then_the_connection_parameters():
    F = bv.RBF([1.5, -0.5, 2.0], s_max=4.0)
    veh = bv.Vehicle(bv.inverse_square(), F, delta=0.3, d=0.1)
    np.testing.assert_array_equal(veh.params, [0.3, 0.1, 1.5, -0.5, 2.0])
    assert bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0)).params.tolist() == [bv.DEFAULT_DELTA, bv.DEFAULT_D]


def test_defaults_and_numbers_are_floats():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=1, d=np.float32(0.5))
    assert (veh.delta, veh.d) == (1.0, 0.5)
    assert type(veh.delta) is float and type(veh.d) is float


@pytest.mark.parametrize("kwargs, error, arg", [
    ({"delta": 0.0}, ValueError, "`delta`"), ({"delta": -0.2}, ValueError, "`delta`"),
    ({"d": float("inf")}, ValueError, "`d`"), ({"d": float("nan")}, ValueError, "`d`"),
    ({"delta": True}, TypeError, "`delta`"), ({"d": "0.2"}, TypeError, "`d`"),
])
def test_geometry_is_validated(kwargs, error, arg):
    with pytest.raises(error, match=arg):
        bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), **kwargs)


def test_stimulus_and_connection_types_are_checked():
    with pytest.raises(TypeError, match="stimulus"):
        bv.Vehicle("inverse-square", bv.linear(s0=3.0))
    with pytest.raises(TypeError, match="connection"):
        bv.Vehicle(bv.inverse_square(), 3.0)


def test_with_connection_keeps_the_rest():
    veh = bv.Vehicle(bv.inverse_distance(), bv.linear(s0=3.0), delta=0.4, d=0.2)
    other = veh.with_connection(bv.RBF([1.0, 0.0], s_max=4.0))
    assert (other.stimulus, other.delta, other.d) == (veh.stimulus, 0.4, 0.2)
    assert isinstance(other.connection, bv.RBF)


def test_json_round_trip_gives_the_same_dynamics():
    veh = bv.Vehicle(bv.inverse_square(g0=3.0, eta=0.5), bv.RBF([2.0, 1.0, -0.5], s_max=3.0), delta=0.25, d=0.1)
    back = bv.Vehicle.from_dict(json.loads(json.dumps(veh.to_dict())))
    np.testing.assert_array_equal(back.params, veh.params)
    P = np.array([[1.0, 2.0, 0.3], [-2.0, 0.5, 2.0]])
    np.testing.assert_array_equal(bv.simulate(back, P, 1.0).poses, bv.simulate(veh, P, 1.0).poses)


def test_from_dict_names_what_is_missing():
    with pytest.raises(ValueError, match="JSON object"):
        bv.Vehicle.from_dict([1, 2])
    data = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0)).to_dict()
    del data["d"]
    with pytest.raises(ValueError, match=r"missing field\(s\) \['d'\]"):
        bv.Vehicle.from_dict(data)

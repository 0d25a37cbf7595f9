"""bv.load_connection reads every format by content; Connection.from_dict never returns None."""

import json

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.connection import CONNECTIONS, Connection, connection_from_dict, register_connection

ONE_OF_EACH = [
    bv.RBF([3.0, 1.0, -1.0], s_max=4.0),
    bv.linear(3.5, 2.0),
    bv.monotone(4),
    bv.Connection.from_expr("3.5 - s + 0.1*sin(s)"),
    bv.Tabulated([0.0, 2.0, 4.0], [3.0, 1.0, -1.0]),
    bv.MLP([{"weights": [[-1.0], [0.5]], "bias": [3.5, 0.0], "activation": "tanh"},
            {"weights": [[1.0, 1.0]], "bias": [0.0], "activation": "identity"}]),
]


def test_every_registered_type_is_covered():
    ours = {k for k, cls in CONNECTIONS.items() if cls.__module__.startswith("bvtheory.")}
    assert {F.kind for F in ONE_OF_EACH} == ours == {"rbf", "linear", "monotone", "expr", "table", "mlp"}


@pytest.mark.parametrize("F", ONE_OF_EACH, ids=lambda F: F.kind)
def test_from_dict_on_the_base_class_and_json_files(F, tmp_path):
    G = Connection.from_dict(F.to_dict())
    assert G is not None and type(G) is type(F) and G == F
    assert bv.load_connection(F.save(tmp_path / "F.json")) == F
    # by content: the name does not matter
    (tmp_path / "F.txt").write_text((tmp_path / "F.json").read_text())
    assert bv.load_connection(tmp_path / "F.txt") == F


@pytest.mark.parametrize("data", [{}, {"type": None}, {"type": "nn"}, {"type": 3}, {"weights": [1.0]}])
def test_from_dict_of_an_unknown_type_raises_naming_it_and_the_known_types(data):
    with pytest.raises(ValueError, match=r"connection field 'type' is .*; known types: \[.*'mlp'.*'table'"):
        Connection.from_dict(data)


def test_a_trial_like_dict_gets_a_hint():
    with pytest.raises(ValueError, match="looks like a trial or vehicle file"):
        connection_from_dict({"connection": {"type": "linear", "s0": 3.0}, "stimulus": "inverse-square"})


def test_a_kind_whose_from_dict_returns_none_is_an_error():
    class Broken(bv.Linear):
        kind = "broken-for-test"

        @classmethod
        def from_dict(cls, data):  # forgets to return
            pass

    register_connection(Broken)
    try:
        with pytest.raises(ValueError, match="returned NoneType, not a Connection"):
            Connection.from_dict({"type": "broken-for-test"})
    finally:
        CONNECTIONS.pop("broken-for-test")


def test_trial_and_vehicle_files(tmp_path):
    F = bv.linear(3.5)
    trial = {"format": 1, "stimulus": "inverse-distance", "reward": 1, "connection": F.to_dict(),
             "vehicle": {"delta": 0.2, "d": 0.05}, "passed": True}
    (tmp_path / "trial-0.json").write_text(json.dumps(trial))
    assert bv.load_connection(tmp_path / "trial-0.json") == F
    vehicle = bv.Vehicle(bv.inverse_square(), F).to_dict()      # not a trial (no stimulus name)
    (tmp_path / "vehicle.json").write_text(json.dumps(vehicle))
    with pytest.raises(ValueError, match="vehicle.json.*looks like a trial or vehicle file"):
        bv.load_connection(tmp_path / "vehicle.json")


def test_every_array_format(tmp_path):
    T = bv.Tabulated([0.0, 1.0, 4.0], [3.0, 2.5, -1.0])
    np.save(tmp_path / "a", np.column_stack([T.s, T.values]))
    np.savez(tmp_path / "b", s=T.s, F=T.values)
    T.save_csv(tmp_path / "c.csv")
    N = ONE_OF_EACH[-1]
    assert isinstance(N, bv.MLP)
    N.save_npz(tmp_path / "d.npz")
    assert bv.load_connection(tmp_path / "a.npy") == T == bv.load_connection(tmp_path / "b.npz") \
        == bv.load_connection(tmp_path / "c.csv")
    assert bv.load_connection(tmp_path / "d.npz") == N


def test_spreadsheet_csv_with_byte_order_mark_and_crlf(tmp_path):
    (tmp_path / "F.csv").write_bytes(b"\xef\xbb\xbfs, F\r\n0,3\r\n2,1\r\n4,-1\r\n")
    assert bv.load_connection(tmp_path / "F.csv") == bv.Tabulated([0.0, 2.0, 4.0], [3.0, 1.0, -1.0])
    (tmp_path / "F.json").write_bytes(b"\xef\xbb\xbf" + json.dumps(bv.linear(3.0).to_dict()).encode())
    assert bv.load_connection(tmp_path / "F.json") == bv.linear(3.0)


def test_errors_name_the_file_and_what_was_expected(tmp_path):
    p = tmp_path / "junk.bin"
    p.write_bytes(b"\x89PNG\r\n")
    with pytest.raises(ValueError) as info:
        bv.load_connection(p)
    msg = str(info.value)
    assert str(p) in msg and "trial file" in msg and "s,F" in msg and "state_dict" in msg and "(n, 2)" in msg
    with pytest.raises(ValueError, match="is not valid JSON"):
        bv.load_connection(_write(tmp_path / "x.json", '{"type": "table", "s": ['))


def _write(p, text):
    p.write_text(text)
    return p

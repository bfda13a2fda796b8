"""PV-map validation: every bad map is refused naming its field; prefixes and patterns expand as documented."""

import pytest

from esdrl.errors import UserError
from esdrl.plants.epics.ioc import DEFAULT_CONFIG
from esdrl.plants.epics.pvmap import PVMapError, build_pv_map, load_pv_map


def base(**changes):
    raw = {
        "prefix": "M:",
        "magnets": 3,
        "setpoints": "Q{i}:SET",
        "readbacks": "Q{i}:RBV",
        "observation": ["X", "Y"],
        "objective": "R",
        "status": "S",
        "limits": {"low": 0.0, "high": 6.0},
    }
    raw.update(changes)
    return raw


def test_patterns_and_prefix_expand():
    m = build_pv_map(base())
    assert m.setpoints == ("M:Q1:SET", "M:Q2:SET", "M:Q3:SET")
    assert m.readbacks[-1] == "M:Q3:RBV" and m.objective == "M:R" and m.status == "M:S"
    assert m.limits.low == (0.0, 0.0, 0.0) and m.limits.ramp is None
    other = m.with_prefix("N:")
    assert other.setpoints[0] == "N:Q1:SET" and other.observation == ("N:X", "N:Y")
    assert m.writable == (0, 1, 2)


def test_shipped_lebt_map():
    m = load_pv_map(DEFAULT_CONFIG)
    assert m.n_magnets == 22 and m.setpoints[0] == "LEBT:Q01:SET" and m.setpoints[-1] == "LEBT:Q22:SET"
    assert m.read_only == (0, 9) and len(m.writable) == 20
    assert load_pv_map(DEFAULT_CONFIG, prefix="LEBT2:").objective == "LEBT2:DIAG:REWARD"


@pytest.mark.parametrize(
    "changes,field",
    [
        ({"colour": "red"}, "pv_map.colour"),
        ({"objective": "X"}, "pv_map.objective"),  # duplicate of an observation PV
        ({"readbacks": ["A", "B"]}, "pv_map.readbacks"),  # 2 names for 3 magnets
        ({"magnets": None}, "pv_map.setpoints"),  # a pattern needs magnets
        ({"limits": {"low": 1.0, "high": 1.0}}, "pv_map.limits"),
        ({"limits": {"low": 0.0, "high": float("nan")}}, "pv_map.limits.high"),
        ({"limits": {"low": 0.0, "high": 6.0, "ramp": 0.0}}, "pv_map.limits.ramp"),
        ({"limits": {"low": [0.0, 0.0], "high": 6.0}}, "pv_map.limits.low"),
        ({"limits": {"low": 0.0, "high": 6.0, "slew": 1}}, "pv_map.limits.slew"),
        ({"read_only": [3]}, "pv_map.read_only"),
        ({"read_only": [0, 1, 2]}, "pv_map.read_only"),
        ({"diagnostics": {"diag..x": "D"}}, "pv_map.diagnostics.diag..x"),
        ({"setpoints": "Q{j}:SET"}, "pv_map.setpoints"),
        ({"objective": None}, "pv_map.objective"),
        ({"step_array": "Q:STEP"}, "pv_map.step_array"),  # without readings
        ({"readings": "R"}, "pv_map.readings"),  # without step_array
    ],
)
def test_bad_maps_are_refused_by_field(changes, field):
    with pytest.raises(PVMapError) as err:
        build_pv_map(base(**changes))
    assert str(err.value).startswith(field), str(err.value)
    assert isinstance(err.value, UserError)


def test_duplicate_setpoint_names_are_refused():
    with pytest.raises(PVMapError, match="also pv_map.setpoints"):
        build_pv_map(base(magnets=None, setpoints=["A", "A", "B"], readbacks=None))


def test_missing_file_is_a_user_error(tmp_path):
    with pytest.raises(PVMapError, match="an existing YAML file"):
        load_pv_map(tmp_path / "none.yaml")


def test_array_pvs_are_optional_named_once_and_read_instead_of_the_readbacks():
    shipped = load_pv_map(DEFAULT_CONFIG)
    assert shipped.setpoint_array == "LEBT:Q:SET_ALL" and shipped.readback_array == "LEBT:Q:RBV_ALL"
    assert shipped.reads()[0] == "LEBT:Q:RBV_ALL" and "LEBT:Q01:RBV" not in shipped.reads()
    assert "LEBT:Q:SET_ALL" in shipped.all_names() and build_pv_map(shipped.raw()) == shipped
    plain = build_pv_map(base())
    assert plain.setpoint_array is None and plain.readback_array is None
    with pytest.raises(PVMapError, match="pv_map.readback_array='M:Q:ALL' is invalid.*also pv_map.setpoint_array"):
        build_pv_map(base(setpoint_array="Q:ALL", readback_array="Q:ALL"))

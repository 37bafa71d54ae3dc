"""The parameter table: names, validation with reasons, MAVProxy files, live effect."""

from __future__ import annotations

import pytest

from autopilot.params import PARAM_TYPE_INT32, PARAM_TYPE_REAL32, ParamTable
from flight_support import airborne


def test_names_are_mavlink_sized_ordered_and_indexed():
    p = ParamTable()
    names = p.names()
    assert len(names) == len(set(names)) == len(p)
    assert all(len(n) <= 16 for n in names)
    for required in ("FENCE_ENABLE", "FENCE_ALT_MAX", "FENCE_MARGIN", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT",
                     "WPNAV_SPEED", "LAND_SPEED", "RTL_ALT", "PSC_POSXY_P", "SIM_GPS_NOISE"):
        assert required in p
    i = p.index("RTL_ALT")
    assert p.name_at(i) == "RTL_ALT"
    with pytest.raises(IndexError):
        p.name_at(len(p))
    assert p.spec("FENCE_ENABLE").mav_type == PARAM_TYPE_INT32
    assert p.spec("FENCE_ALT_MAX").mav_type == PARAM_TYPE_REAL32


def test_set_and_get():
    p = ParamTable()
    assert p.set("RTL_ALT", 2000) == 2000.0
    assert p.get("RTL_ALT") == 2000.0 and p["RTL_ALT"] == 2000.0


@pytest.mark.parametrize("name,value,reason", [
    ("FENCE_ALT_MAX", 5000, "above the maximum"),
    ("LAND_SPEED", 1, "below the minimum"),
    ("FENCE_ENABLE", 0.5, "must be an integer"),
    ("FENCE_ACTION", 3, "is not one of"),
    ("WPNAV_SPEED", float("nan"), "not a finite number"),
    ("WPNAV_SPEED", "fast", "not a number"),
    ("NO_SUCH_PARAM", 1, "unknown parameter"),
])
def test_bad_values_are_refused_with_a_reason(name, value, reason):
    p = ParamTable()
    before = p.items()
    with pytest.raises(ValueError, match=reason):
        p.set(name, value)
    assert p.items() == before


def test_load_a_mavproxy_param_file(tmp_path):
    f = tmp_path / "vehicle.parm"
    f.write_text("# saved by MAVProxy\nRTL_ALT 1000\nFENCE_ALT_MAX  20.5\nWPNAV_SPEED,300\n\n")
    p = ParamTable()
    assert p.load_file(f) == 3
    assert (p["RTL_ALT"], p["FENCE_ALT_MAX"], p["WPNAV_SPEED"]) == (1000.0, 20.5, 300.0)
    # the table round-trips through its own file format
    g = tmp_path / "again.parm"
    g.write_text(p.save_text())
    q = ParamTable()
    q.load_file(g)
    assert q.items() == p.items()


@pytest.mark.parametrize("text,reason", [
    ("RTL_ALT 1000\nFENCE_ALT_MAX 99999\n", ":2: FENCE_ALT_MAX: 99999 is above the maximum"),
    ("RTL_ALT 1000\nBOGUS 1\n", ":2: unknown parameter 'BOGUS'"),
    ("RTL_ALT ten\n", ":1: RTL_ALT: 'ten' is not a number"),
    ("RTL_ALT\n", ":1: expected 'NAME VALUE'"),
])
def test_bad_files_are_refused_atomically(tmp_path, text, reason):
    f = tmp_path / "bad.parm"
    f.write_text(text)
    p = ParamTable()
    with pytest.raises(ValueError, match=reason.replace("(", r"\(")):
        p.load_file(f)
    assert p["RTL_ALT"] == 1500.0  # nothing applied


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="cannot read parameter file"):
        ParamTable().load_file(tmp_path / "nope.parm")


def test_vehicle_loads_its_param_file(tmp_path):
    from autopilot.vehicle import Vehicle, VehicleConfig
    f = tmp_path / "v.parm"
    f.write_text("FENCE_ALT_MAX 12\nSIM_GPS_NOISE 0.1\n")
    v = Vehicle(VehicleConfig(param_file=str(f)))
    assert v.params["FENCE_ALT_MAX"] == 12.0
    assert v.fence.config.alt_max == 12.0
    assert v.sensors.config.gps_noise_m == 0.1


def test_changes_take_effect_live():
    v = airborne(3.0)
    assert v.set_position_target_local(1.5, 0.5, -15.0).ok  # under the default 30 m ceiling
    v.params.set("FENCE_ALT_MAX", 10)
    res = v.set_position_target_local(1.5, 0.5, -15.0)
    assert not res.ok and res.reason.startswith("Fence: ")
    v.params.set("WPNAV_SPEED", 150)
    assert v.controller.gains.speed_xy == 1.5
    v.params.set("PSC_POSXY_P", 0.8)
    assert v.controller.gains.pos_xy_p == 0.8

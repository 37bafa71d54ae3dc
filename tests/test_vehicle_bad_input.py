"""Bad input to the Vehicle API: refused or ignored with a reason, never an exception, never a broken state."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot.mission_items import MissionItem
from flight_support import airborne

weird = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**9, 10**9),
                  st.sampled_from([None, "x", "", 1e308, -0.0]))

calls = st.one_of(
    st.tuples(st.just("set_mode"), st.tuples(weird)),
    st.tuples(st.just("set_mode"), st.tuples(st.sampled_from([0, 3, 4, 5, 6, 9, 17, 2, 99]))),
    st.tuples(st.just("arm"), st.tuples()),
    st.tuples(st.just("disarm"), st.tuples()),
    st.tuples(st.just("takeoff"), st.tuples(weird)),
    st.tuples(st.just("land"), st.tuples()),
    st.tuples(st.just("rtl"), st.tuples()),
    st.tuples(st.just("start_mission"), st.tuples()),
    st.tuples(st.just("set_position_target_local"), st.tuples(weird, weird, weird)),
    st.tuples(st.just("set_position_target_local"),
              st.tuples(st.floats(-5, 45), st.floats(-5, 45), st.floats(-35, 1))),
    st.tuples(st.just("set_position_target_global"), st.tuples(weird, weird, weird)),
    st.tuples(st.just("reposition"), st.tuples(weird, weird, weird)),
    st.tuples(st.just("set_mission_current"), st.tuples(weird)),
    st.tuples(st.just("clear_mission"), st.tuples()),
    st.tuples(st.just("mission"), st.tuples(st.lists(st.tuples(st.sampled_from([16, 20, 21, 22, 19, 178, 999]),
                                                               st.sampled_from([0, 1, 3, 6, 2, 42]), weird, weird, weird),
                                                     max_size=5))),
    st.tuples(st.just("param"), st.tuples(st.sampled_from(["FENCE_ALT_MAX", "WPNAV_SPEED", "BOGUS", "FS_GCS_ENABLE"]),
                                          weird)),
    st.tuples(st.just("run"), st.tuples(st.floats(0.0, 1.0))),
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(calls, min_size=1, max_size=12))
def test_random_commands_never_raise(seq):
    v = airborne(3.0)
    for name, args in seq:
        if name == "run":
            v.run_for(args[0])
        elif name == "mission":
            items = [MissionItem(0, 16)] + [MissionItem(i + 1, c, f, x=_num(x), y=_num(y), z=_num(z))
                                            for i, (c, f, x, y, z) in enumerate(args[0])]
            res = v.set_mission(items)
            assert isinstance(res.ok, bool)
        elif name == "param":
            try:
                v.params.set(*args)
            except ValueError as exc:
                assert str(exc)
        else:
            res = getattr(v, name)(*args)
            assert isinstance(res.ok, bool) and isinstance(res.reason, str)
            if not res.ok:
                assert res.reason
    v.run_for(0.5)
    assert all(math.isfinite(x) for x in v.position_ned + v.velocity_ned + v.attitude)
    assert all(math.isfinite(x) for x in v.true_position_ned())


def _num(x):
    return x if isinstance(x, (int, float)) and not isinstance(x, bool) else 0.0

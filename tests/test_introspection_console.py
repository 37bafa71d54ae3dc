"""The station's console view: what it shows from messages and explanations, and the mailbox estimate."""

from __future__ import annotations

import pytest
from rich.console import Console

from introspection.console import ConsoleView, bar
from introspection.explainer import Explainer
from protocol.mavlink import mavlink
from synthetic import decisions


def _parsed(msg, sysid=1, compid=1):
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return mavlink.MAVLink(None).parse_buffer(msg.pack(mav))[0]


def _render(view) -> str:
    console = Console(width=120, record=True, color_system=None)
    console.print(view.render())
    return console.export_text()


def test_map_marks_where_the_readings_put_the_mailbox():
    """The '?' cells are the posterior's region the long text describes, and the panel says it in words."""
    view = ConsoleView()
    explainer = Explainer()
    for d in decisions(3):
        view.add_explanation(explainer.explain(d))
    belief = view.last.belief
    assert belief is not None and belief.region
    text = _render(view)
    assert "?" in view.render_square().renderable.plain
    assert f"mailbox {belief.words()}" in text


def test_view_shows_mode_bars_path_and_texts():
    view = ConsoleView()
    hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                           4, mavlink.MAV_STATE_ACTIVE, 3)
    view.observe(_parsed(hb))
    assert view.mode == "GUIDED" and view.armed is True
    explainer = Explainer()
    for d in decisions(15, seed=3):
        view.add_explanation(explainer.explain(d, (253, 191)))
    out = _render(view)
    assert "GUIDED" in out and "ARMED" in out
    for name in ("left", "right", "forward", "backward"):
        assert name in out
    assert "@" in out and "·" in out
    assert view.last.long in out.replace("\n", "") or view.last.long[:40] in out
    assert len(view.path) == 15


def test_view_before_any_decision_and_vehicle_statustext():
    view = ConsoleView()
    assert "waiting for decisions" in _render(view)
    view.observe(_parsed(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, b"Fence: target outside", 0, 0)))
    assert "[1] Fence: target outside" in _render(view)


def test_bar():
    assert bar(0.5, 10) == "█████░░░░░" and bar(1.2, 4) == "████" and bar(-1, 4) == "░░░░"


def test_counterfactual_questions_typed_in_the_console():
    view = ConsoleView()
    assert view.answer("why right") == "no decision yet"
    explainer = Explainer()
    ds = list(decisions(6, seed=3))
    for d in ds:
        view.add_explanation(explainer.explain(d, (253, 191)))
    e = view.last
    other = next(a for a in ("left", "right", "forward", "backward") if a != ("left", "right", "forward", "backward")[e.decision.action])
    assert view.answer(f"why {other}") == f"Step {e.decision.step}, why not {other}? {e.why_not(other)[1]}."
    assert view.answer(f"Why not {other}?") == view.answer(f"why {e.decision.step} {other}")
    chosen = ("left", "right", "forward", "backward")[e.decision.action]
    assert view.answer(f"why {chosen}") == f"at step {e.decision.step} I did move {chosen}"
    assert "no decision at step 999" in view.answer("why 999 left")
    assert "unknown action" in view.answer("why 2 up")
    assert view.answer("hello there you").startswith("ask: why")


def test_find_after_the_last_decision_is_learnt_from_the_vehicle_range_sensor():
    view = ConsoleView()
    view.observe(_parsed(mavlink.MAVLink_local_position_ned_message(0, 12.5, 20.5, -5, 0, 0, 0)))
    view.observe(_parsed(mavlink.MAVLink_distance_sensor_message(0, 0, 5657, 230, 4, 0, 0, 255)))
    assert view.found == 0 and not view.found_at
    view.observe(_parsed(mavlink.MAVLink_local_position_ned_message(0, 13.5, 20.5, -5, 0, 0, 0)))
    view.observe(_parsed(mavlink.MAVLink_distance_sensor_message(0, 0, 5657, 10, 4, 1, 0, 255)))
    assert view.found == 1 and view.found_at == [(13.5, 20.5)]
    assert view.range_m == pytest.approx(0.1)
    # a sensor of another component is not the mailbox range
    view.observe(_parsed(mavlink.MAVLink_distance_sensor_message(0, 0, 5657, 10, 4, 7, 0, 255), compid=158))
    assert view.found == 1

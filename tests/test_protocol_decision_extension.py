"""protocol.decision_extension: the decision's companion ("xrl+"), on the wire and in the station and replay."""

from __future__ import annotations

import csv
import math
from dataclasses import replace

import pytest

from introspection.explainer import Explainer
from introspection.replay import replay_log, write_csv
from introspection.tlog import TlogWriter
from protocol.decision import Decision, Estimates
from protocol.decision_extension import DecisionExtension, is_extension
from protocol.mavlink import mavlink

NAN = math.nan


def _wire(msg):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    return mavlink.MAVLink(None).parse_buffer(msg.pack(mav))[0]


def test_round_trip_as_float32() -> None:
    """What the pilot sends is what the station reads (NaN stays NaN)."""
    ext = DecisionExtension(17, 2, (3.0, 5.0, NAN, 8.0), (9.0, 12.0, NAN, 20.0), (0.9, 0.7, 1.2))
    back = DecisionExtension.from_message(_wire(ext.encode()))
    assert (back.step, back.episode) == (17, 2) and back.steps_low[:2] == (3.0, 5.0) and math.isnan(back.steps_low[2])
    assert back.range_sigma == pytest.approx((0.9, 0.7, 1.2), rel=1e-6)
    assert is_extension(_wire(ext.encode()))
    assert back.order_matrix() is None  # not carried
    ordered = DecisionExtension(3, steps_order=(0.9, 0.2, 0.5, 1.0, 0.0, 0.75))
    m = DecisionExtension.from_message(_wire(ordered.encode())).order_matrix()
    assert m[0][1] == pytest.approx(0.9) and m[1][0] == pytest.approx(0.1) and m[3][2] == pytest.approx(0.25)
    assert not is_extension(_wire(Decision(step=1, action=0, q=(1, 2, 3, 4), r_max=100.0).encode()))
    assert math.isnan(back.belief_noise)
    assert DecisionExtension.from_message(_wire(DecisionExtension(4, belief_noise=0.8).encode())).belief_noise == \
        pytest.approx(0.8)


def test_a_version_1_companion_reads_as_the_count_filter() -> None:
    """A log written before the belief noise was carried: its data[20] is padding (0), not an exact likelihood."""
    data = DecisionExtension(5, range_sigma=(0.3, 0.2, 0.4)).to_floats()
    data[0], data[20] = 1.0, 0.0
    back = DecisionExtension.from_message(_wire(mavlink.MAVLink_debug_float_array_message(0, b"xrl+", 5, data)))
    assert back.range_sigma == pytest.approx((0.3, 0.2, 0.4)) and math.isnan(back.belief_noise)


@pytest.mark.parametrize("kw, match", [
    ({"steps_low": (1.0, -2.0, 3.0, 4.0)}, "steps_low must be 4 numbers"),
    ({"steps_high": (1.0, 2.0, 3.0)}, "steps_high must be 4 numbers"),
    ({"range_sigma": (math.inf, 0.0, 1.0)}, "range sigma must be 3 numbers"),
    ({"steps_order": (0.5,) * 5 + (1.5,)}, "steps order must be 6 shares"),
    ({"belief_noise": -0.1}, "belief noise must be a number"),
])
def test_bad_values_are_refused(kw, match) -> None:
    with pytest.raises(ValueError, match=match):
        DecisionExtension(1, **kw)


def test_a_bad_payload_is_refused_on_decoding() -> None:
    msg = mavlink.MAVLink_debug_float_array_message(0, b"xrl+", 1, [9.0] + [0.0] * 57)
    with pytest.raises(ValueError, match="unsupported decision extension version"):
        DecisionExtension.from_message(_wire(msg))


def _decision(step: int) -> Decision:
    est = Estimates(rollout_success=(1.0, 1.0, 1.0, 1.0), rollout_steps=(14.0, 16.0, 12.0, 18.0),
                    rollout_spread=(0.0,) * 4, rollout_candidates=3)
    return Decision(step=step, action=2, q=(1.0, 2.0, 3.0, 0.5), r_max=100.0, north=10.5, east=10.5, range_m=8.0,
                    time_usec=step * 2_000_000, estimates=est)


def test_the_interval_reaches_the_text_and_the_records(tmp_path) -> None:
    """Sent before its decision, the companion's interval is in the long text and the CSV; replay says the same."""
    tlog = TlogWriter(tmp_path / "a.tlog")
    live = Explainer()
    texts = []
    for step in range(3):
        ext = DecisionExtension(step, 0, (10.0, 12.0, 9.0 - step, 15.0), (18.0, 20.0, 16.0 - step, 22.0))
        for msg in (_wire(ext.encode()), _wire(_decision(step).encode())):
            tlog.write(msg)
            if is_extension(msg):
                live.note_extension(DecisionExtension.from_message(msg), (1, 191))
            else:
                texts.append(live.explain(Decision.from_message(msg), (1, 191)).long)
    tlog.close()
    assert "about 12 steps (80 %: 9-16) to the mailbox" in texts[0]
    assert "about 12 steps (24 s; 80 %: 8-15) to the mailbox" in texts[1]  # 2 simulated s per move by then
    result = replay_log(tmp_path / "a.tlog")
    assert [e.long for e in result.explanations] == texts
    rows = list(csv.DictReader(write_csv(result, tmp_path / "d.csv").open()))
    assert float(rows[1]["steps_low_forward"]) == 8.0 and float(rows[1]["steps_high_forward"]) == 15.0


def test_without_a_companion_the_decision_is_explained_without_it() -> None:
    """A lost companion: no interval, nothing else changes; a companion for another step is not used."""
    e = Explainer()
    e.note_extension(DecisionExtension(5, 0, (1.0,) * 4, (2.0,) * 4), (1, 191))
    text = e.explain(_decision(4), (1, 191)).long
    assert "80 %" not in text and "about 12 steps" in text
    assert e.explain(replace(_decision(5)), (1, 191)).extension is not None

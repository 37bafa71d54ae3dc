"""The ground floor: the words every package shares, defined once (stdlib, numpy and pymavlink only).

It imports no other package of the project, and this file imports none of its modules, so
`protocol.actions` can be used without loading pymavlink (the flight simulator does that).

| module | holds |
|---|---|
| `actions.py` | the four actions, their grid moves, per-action column names |
| `tasks.py` | the two tasks |
| `state.py` | the observation modes, the discrete state and its normalisation key |
| `decision.py` | the decision message (DEBUG_FLOAT_ARRAY "xrl"): layout and codec |
| `mavlink.py` | MAVLink 2 with the ardupilotmega dialect, system/component ids, connections, logs |
| `statustext.py` | STATUSTEXT chunking and reassembly |
| `errors.py` | the error type the CLI reports in one line |
"""

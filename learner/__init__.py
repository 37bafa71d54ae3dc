"""Gymnasium environments, DQN training, Q-value probes, evaluation and the MAVLink pilot.

Importing this package registers the environments:
`xdrone/MailboxEpisodic-v0` and `xdrone/MailboxNonEpisodic-v0` (grid backend), and
`xdrone/MailboxFlight-v0` (flight backend: pass `connect=` a pymavlink connection string and `task=`).
"""

from gymnasium.envs.registration import register, registry

_ENVS = {
    "xdrone/MailboxEpisodic-v0": {"task": "episodic"},
    "xdrone/MailboxNonEpisodic-v0": {"task": "non-episodic"},
}
for _id, _kw in _ENVS.items():
    if _id not in registry:
        register(id=_id, entry_point="learner.task.grid_env:make_grid_env", kwargs=_kw)
if "xdrone/MailboxFlight-v0" not in registry:
    register(id="xdrone/MailboxFlight-v0", entry_point="learner.flight.env:make_flight_env")

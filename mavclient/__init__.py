"""The ground side of the MAVLink link: the pilot's connection, lockstep grants, heartbeats."""

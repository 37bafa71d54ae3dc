"""Scenarios (`xdrone mission FILE.toml`): the TOML file format, the process launcher, the report and its checks.

Called scenarios here so that "mission" keeps its MAVLink meaning: the autopilot's waypoint missions.
"""

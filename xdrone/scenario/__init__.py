"""Scripted missions: the TOML scenario format, the process launcher, the report and its checks."""

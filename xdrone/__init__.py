"""xdrone: an explainable drone autopilot (command-line entry point and shared errors)."""

__version__ = "0.1.0"

"""Introspection: success probabilities from Q-values, explanations, the ground station and log replay.

Nothing here imports torch or JSBSim: the ground station runs on any machine with numpy and
pymavlink, and talks to the rest only over MAVLink.
"""

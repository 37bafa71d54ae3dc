"""Experiments: the paper's protocol, evaluation, finds, figures and hyper-parameter sweeps."""

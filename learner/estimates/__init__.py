"""Success and step estimates: Monte-Carlo rollouts, per-decision estimates, truth and fidelity."""

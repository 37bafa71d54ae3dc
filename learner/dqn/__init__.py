"""DQN training with Stable-Baselines3: settings, the training run, probes, logs, loading models."""

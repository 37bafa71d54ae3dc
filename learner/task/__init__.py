"""The search task: the Gymnasium environment, the observation codec, the belief, the rewards."""

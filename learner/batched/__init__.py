"""The batched trainer: many DQN agents trained as one stacked network in torch."""

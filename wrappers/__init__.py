"""rss_gym.wrappers: Gymnasium wrappers and policy wrappers (InstructionNoise, ResidualSteering)."""

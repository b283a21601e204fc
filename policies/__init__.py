"""rss_gym.policies: text encoders, language-conditioned BC policies and MCSI training."""

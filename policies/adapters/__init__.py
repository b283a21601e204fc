"""Adapters that make policies from elsewhere follow rss-gym's policy protocol
(:mod:`rss_gym.policies.protocol`): one module per source. Each imports its optional
dependencies only when used, so importing this package needs none of them."""

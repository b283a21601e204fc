"""Language versions of gymnasium-robotics' Fetch envs."""

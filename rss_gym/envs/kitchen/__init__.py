"""A language version of gymnasium-robotics' FrankaKitchen."""

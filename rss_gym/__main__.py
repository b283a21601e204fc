"""``python -m rss_gym``: the ``rss-gym`` command."""

from rss_gym.cli import main

if __name__ == "__main__":
    main()

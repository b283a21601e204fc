"""A language version of Meta-World MT10 (optional extra: pip install 'rss-gym[metaworld]')."""

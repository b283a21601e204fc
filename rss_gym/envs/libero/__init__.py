"""The real LIBERO through hf-libero, offline (optional extra: pip install "rss-gym[libero]").

Nothing here is imported by ``import rss_gym``: the env ids are registered by name and this
package, with hf-libero, is imported when one of them is made.
"""

"""MJCF assets of the operating room, installed as the package data ``or_env.assets``."""

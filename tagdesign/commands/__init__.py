"""Subcommands of ``tagdesign``: one module each, with ``register(subparsers)`` and an ``ORDER``."""

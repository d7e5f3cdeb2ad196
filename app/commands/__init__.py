"""Subcommands of the ``skylight`` CLI, one module each."""

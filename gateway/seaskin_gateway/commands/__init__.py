"""Subcommands of ``seaskin-gateway``: one module each (see cli_support)."""

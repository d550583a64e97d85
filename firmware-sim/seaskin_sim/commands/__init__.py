"""Subcommands of ``seaskin-sim``: one module each (see seaskin_gateway.cli_support)."""

"""Subcommands of ``seaskin-host``: one module each (see seaskin_gateway.cli_support)."""

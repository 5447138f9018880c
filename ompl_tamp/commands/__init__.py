"""Subcommands of the ompl-tamp command, one module each."""

"""radarflow.cli: the Typer command line."""

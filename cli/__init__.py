"""The `oih` command line (Typer)."""

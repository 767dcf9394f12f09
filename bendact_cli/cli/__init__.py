"""Command-line layer: thin typer commands that parse, load a spec, call one engine, write, exit."""

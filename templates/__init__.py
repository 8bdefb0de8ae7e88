"""Data package: shipped templates files (TOML/Jinja2), reachable from an installed wheel."""

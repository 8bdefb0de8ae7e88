"""Data package: shipped studies files (TOML/Jinja2), reachable from an installed wheel."""

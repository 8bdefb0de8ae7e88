"""Data package: shipped robots files (TOML/Jinja2), reachable from an installed wheel."""

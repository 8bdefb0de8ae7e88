"""``armgen robots``: every robot that loads by name, shipped robot files and the model zoo (:func:`armgen.robots`)."""

from __future__ import annotations

import armgen


def add_parser(sub):
    """Register ``robots``."""
    return sub.add_parser(
        "robots", help="list the robots that load by name (shipped files and the model zoo)",
        description="List every robot name that armgen check, generate, a study's plant/model and "
                    "armgen.load_robot take without a file: the shipped robot files and the model zoo's arms "
                    "of example-robot-data (armgen's [robots] extra), with their joints, where they come from "
                    "and whether they load here. A bare name is looked for beside the study, then in the "
                    "current folder, then among the shipped robots, then in the zoo; zoo:<name> names a zoo arm.")


def run(args) -> int:
    """Print the table."""
    rows = [("name", "joints", "installed", "source")]
    for r in armgen.robots():
        source = f"{r.kind}, {r.source}"
        if r.shadowed:
            source += f" ({r.name} alone loads the shipped file)"
        rows.append((r.name if not r.shadowed else f"zoo:{r.name}", "?" if r.joints is None else str(r.joints),
                     "yes" if r.installed else "no", source))
    widths = [max(len(row[k]) for row in rows) for k in range(3)]
    for row in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths)) + "  " + row[3])
    return 0

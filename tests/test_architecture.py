"""The layering ARCHITECTURE.md states, held: derive never imports runtime, and no module imports another that
imports it back at import time (module-level imports only: an import inside a function runs when it is called)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"derive": "armgen.derive", "runtime": "armgen.runtime", "armgen": "armgen"}


def modules() -> dict[str, Path]:
    out = {}
    for folder, name in PACKAGES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([name, *parts])] = path
    return out


def imported(path: Path, module: str, *, top_level: bool) -> set[str]:
    """armgen modules that ``path`` imports (at module level only, when ``top_level``; TYPE_CHECKING blocks are
    never run)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = []

    def visit(body):
        for node in body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                nodes.append(node)
            elif isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                continue
            elif isinstance(node, (ast.If, ast.Try, ast.With)):
                visit(node.body)
                for extra in (getattr(node, "orelse", []), getattr(node, "finalbody", []),
                              *[h.body for h in getattr(node, "handlers", [])]):
                    visit(extra)
            elif not top_level and hasattr(node, "body"):
                visit(node.body)
    visit(tree.body)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        else:
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return {m for m in out if m.startswith("armgen")}


def test_derive_never_imports_runtime():
    bad = [(m, i) for m, p in modules().items() if m.startswith("armgen.derive")
           for i in imported(p, m, top_level=False) if i.startswith("armgen.runtime")]
    assert bad == []


def test_no_import_cycle_at_import_time():
    mods = modules()
    graph = {m: {i for i in imported(p, m, top_level=True) if i in mods and i != m} for m, p in mods.items()}
    # a package's __init__ importing its own submodules is how Python packages work; cycles through them are not
    state, stack, cycles = {}, [], []

    def walk(m):
        state[m] = 1
        stack.append(m)
        for nxt in sorted(graph[m]):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt):] + [nxt]
                if not all(cycle[k + 1].startswith(cycle[k] + ".") or cycle[k].startswith(cycle[k + 1] + ".")
                           for k in range(len(cycle) - 1)):
                    cycles.append(cycle)
            elif nxt not in state:
                walk(nxt)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            walk(m)
    assert cycles == []


def test_the_checks_see_imports():
    """The scanner finds module-level and nested imports (the tests above could not fail otherwise)."""
    mods = modules()
    top = imported(mods["armgen.runtime.study_run"], "armgen.runtime.study_run", top_level=True)
    assert "armgen.runtime.loops" in top and "armgen.derive.study" in top
    nested = imported(mods["armgen.runtime.study_run"], "armgen.runtime.study_run", top_level=False)
    assert "armgen.derive.control.closed_loop" in nested - top

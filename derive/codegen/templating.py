"""The one Jinja2 environment that renders every template of :mod:`armgen.templates` (``*.j2``): the generated
folder's loader, Makefile, CMakeLists.txt and README (:mod:`armgen.derive.codegen.folder`), every manifest
(:mod:`armgen.derive.codegen.manifest`) and the exported C folder (:mod:`armgen.derive.codegen.export`).

Templates are read through ``importlib.resources`` (an installed wheel works). Options: an undefined name is an
error (``StrictUndefined``), no HTML escaping, a template's final newline kept, and a block tag's line
takes no room of its own: ``trim_blocks`` (the newline after a ``{% … %}`` tag is dropped; ``+%}`` keeps it) and
``lstrip_blocks`` (blanks before a tag on its line are dropped). Filter ``pyrepr``: a deterministic Python
literal. The environment is made once per process: it keeps every template compiled (about 4 ms each; a warm
sampled run renders 15 to find its libraries in the build cache).
"""

from __future__ import annotations

import functools
from importlib import resources

from armgen.derive.errors import ArmgenError


def _pyrepr(value) -> str:
    """A deterministic Python literal (floats: shortest round-trip repr)."""
    if isinstance(value, float):
        return repr(float(value))
    return repr(value)


def _load(name: str):
    res = resources.files("armgen.templates") / name
    if not res.is_file():
        return None
    return res.read_text(encoding="utf-8"), None, lambda: True


@functools.lru_cache(maxsize=1)
def environment():
    """The Jinja2 environment of :mod:`armgen.templates` (made on first use, then shared)."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.FunctionLoader(_load), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False)
    env.filters["pyrepr"] = _pyrepr
    return env


def render(template: str, /, **context) -> str:
    """Render ``armgen.templates/<template>`` with ``context`` (an undefined name is an error; a missing template
    an :class:`ArmgenError` naming it)."""
    import jinja2
    try:
        return environment().get_template(template).render(**context)
    except jinja2.TemplateNotFound:
        raise ArmgenError(f"template {template!r} not found in armgen.templates (broken installation?)") from None

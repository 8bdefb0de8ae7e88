"""docs/files.md is what docs/make_files_md.py renders from the field tables, and lists every field once."""

import importlib.util
import re

import pytest
from pathlib import Path

from armgen.derive.mechanics.robot import ROBOT_FIELDS
from armgen.derive.study import STUDY_FIELDS, TERM_FIELDS
from armgen.runtime.sweep.schema import MEASUREMENT_AXES, SWEEP_FIELDS

ROOT = Path(__file__).resolve().parents[1]


def make_files_md():
    spec = importlib.util.spec_from_file_location("make_files_md", ROOT / "docs" / "make_files_md.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_page_is_the_rendering_of_the_field_tables():
    committed = (ROOT / "docs" / "files.md").read_text(encoding="utf-8")
    assert committed == make_files_md().render(), "docs/files.md is stale: run python docs/make_files_md.py"


def test_every_field_of_every_table_is_one_row_of_its_section():
    page = (ROOT / "docs" / "files.md").read_text(encoding="utf-8")
    sections = re.split(r"^## ", page, flags=re.M)[1:]
    assert len(sections) == 5
    for table, section in zip((STUDY_FIELDS, TERM_FIELDS, ROBOT_FIELDS, SWEEP_FIELDS, MEASUREMENT_AXES), sections):
        names = re.findall(r"^\| `([^`]+)` \|", section, re.M)
        assert names == [f.name for f in table.fields.values()], section.splitlines()[0]
        assert len(set(names)) == len(names)


def test_a_row_states_the_validators_range_unit_and_default():
    page = (ROOT / "docs" / "files.md").read_text(encoding="utf-8")
    row = re.search(r"^\| `simulation\.rtol` \|.*$", page, re.M).group(0)
    assert "in [1e-14, 0.01]" in row and "`1e-08`" in row
    row = re.search(r"^\| `links\[\]\.mass` \|.*$", page, re.M).group(0)
    assert "| kg |" in row and "≥ 0" in row and "*required*" in row


def test_check_mode_reports_a_stale_page(tmp_path, monkeypatch, capsys):
    module = make_files_md()
    stale = tmp_path / "files.md"
    stale.write_text(module.render() + "a line the fields do not give\n", encoding="utf-8")
    monkeypatch.setattr(module, "PAGE", stale)
    assert module.main(["--check"]) == 1 and "differs" in capsys.readouterr().out
    stale.write_text(module.render(), encoding="utf-8")
    assert module.main(["--check"]) == 0


# ---------------------------------------------------------------------------------------------- JSON Schemas
def schemas():
    import json
    module = make_files_md()
    return module, {kind: json.loads((module.SCHEMAS / name).read_text(encoding="utf-8"))
                    for kind, (_, name, _) in module.SCHEMA_FILES.items()}


def test_the_committed_schemas_are_what_the_field_tables_give_and_valid_json_schemas():
    import jsonschema
    module, committed = schemas()
    texts = module.schema_texts()
    for kind, (_, name, _) in module.SCHEMA_FILES.items():
        assert (module.SCHEMAS / name).read_text(encoding="utf-8") == texts[name], f"{name} is stale"
        jsonschema.Draft202012Validator.check_schema(committed[kind])


def test_every_shipped_file_is_valid_under_its_schema():
    import jsonschema
    import tomllib
    _, committed = schemas()
    root = Path(__file__).resolve().parents[1]
    for kind, pattern in (("study", "studies/*.toml"), ("robot", "robots/*.toml"), ("sweep", "sweeps/*.toml")):
        checker = jsonschema.Draft202012Validator(committed[kind])
        files = sorted(root.glob(pattern))
        checked = 0
        for f in files:
            data = tomllib.loads(f.read_text(encoding="utf-8"))
            if kind == "robot" and "links" not in data:
                continue          # a URDF wrapper: its keys are the URDF reader's, not the DH table's
            errors = [e.message for e in checker.iter_errors(data)]
            assert not errors, (f.name, errors[:3])
            checked += 1
        assert checked >= 5, kind


def test_a_value_out_of_range_fails_the_schema_and_the_validator_alike():
    """Every bounded number of the study's one-level tables, set just past its bound: the schema and armgen's
    validator both refuse it (the validator naming the field)."""
    import copy
    import math
    import tomllib
    import jsonschema
    from armgen.derive.errors import InputError
    from armgen.derive.study import STUDY_FIELDS, shipped_study_path, study_from_dict
    _, committed = schemas()
    checker = jsonschema.Draft202012Validator(committed["study"])
    paper = tomllib.loads(shipped_study_path("paper").read_text())
    cases = 0
    for f in STUDY_FIELDS.fields.values():
        table, _, key = f.name.partition(".")
        if f.kind not in ("number", "integer") or "." in key or table not in ("design", "simulation", "fuzzy",
                                                                             "sampling", "gains"):
            continue
        for bad in ([f.low - 1.0 if not f.strict_low else f.low] if f.low > -math.inf else []) + \
                   ([f.high * 10 + 1] if f.high < math.inf else []):
            data = copy.deepcopy(paper)
            data.setdefault(table, {})[key] = int(bad) if f.kind == "integer" else bad
            data.get("simulation", {}).pop("periods" if key == "horizon" else "", None)
            assert list(checker.iter_errors(data)), f.name
            with pytest.raises(InputError) as err:
                study_from_dict(data, source="t.toml", base=shipped_study_path("paper").parent)
            assert f.name in str(err.value), (f.name, str(err.value))
            cases += 1
    assert cases >= 15

"""docs/files.md is what docs/make_files_md.py renders from the field tables, and lists every field once."""

import importlib.util
import re
from pathlib import Path

from armgen.derive.mechanics.robot import ROBOT_FIELDS
from armgen.derive.study import STUDY_FIELDS, TERM_FIELDS
from armgen.runtime.sweep.schema import SWEEP_FIELDS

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
    assert len(sections) == 4
    for table, section in zip((STUDY_FIELDS, TERM_FIELDS, ROBOT_FIELDS, SWEEP_FIELDS), sections):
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

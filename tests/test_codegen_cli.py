"""``armgen generate``: the command line writes a verified folder; errors are exit codes, not tracebacks."""

import pytest

from armgen.derive.codegen.manifest import verify_generated
from armgen.runtime.cli import main

NAME = "two_link_paper"


def test_generate_writes_a_verified_folder(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["generate", NAME, "--out", str(out)]) == 0
    m = verify_generated(out)
    assert m["name"] == NAME and len(m["functions"]) == 12
    assert {f"{NAME}.c", f"{NAME}.h", "Makefile", "CMakeLists.txt", f"{NAME}_loader.py"} <= set(m["files"])
    printed = capsys.readouterr().out
    assert f"{NAME}.c" in printed and "manifest.json" in printed


def test_default_out_is_generated_name_under_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["generate", NAME, "--strict"]) == 0
    assert (tmp_path / "generated" / NAME / "manifest.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["generated"]


def test_generate_from_a_robot_file_path(tmp_path):
    from armgen.derive.mechanics.locate import shipped_robot_path
    src = tmp_path / "arm.toml"
    src.write_text(shipped_robot_path("two_link_paper_nominal").read_text())
    assert main(["generate", str(src), "--out", str(tmp_path / "o")]) == 0
    m = verify_generated(tmp_path / "o")
    assert m["name"] == "two_link_paper_nominal" and "robot:arm.toml" in m["inputs"]


def test_help_works(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["generate", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--out" in out and "--strict" in out and "manifest.json" in out


def test_missing_robot_exits_2_with_a_message(tmp_path, capsys):
    assert main(["generate", str(tmp_path / "nothere.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "nothere.toml" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_a_folder_of_the_users_gains_armgen_files_and_keeps_its_own(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("x")
    (tmp_path / "README.md").write_text("my readme")
    assert main(["generate", NAME, "--out", str(tmp_path)]) == 2  # README.md is the user's: refused by name
    err = capsys.readouterr().err
    assert "README.md" in err and "--force" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "keep.txt"]  # nothing written
    (tmp_path / "README.md").unlink()
    assert main(["generate", NAME, "--out", str(tmp_path)]) == 0
    assert (tmp_path / "keep.txt").read_text() == "x"
    verify_generated(tmp_path)

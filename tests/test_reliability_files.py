"""Reliability, hostile file systems: armgen writes only its own files, atomically; paths are checked before
anything is computed; a failed run never replaces a good result; signals leave nothing behind; a generated
folder that does not match its manifest is refused by every reader (issue #17)."""

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import time

import pytest
from hostile import armgen, hanging_compiler, one_line, running, snapshot
from poison import poisoned
from sweep_helpers import SMALL_STUDY

from armgen.derive.codegen import folder as codegen
from armgen.derive.codegen.manifest import manifest_bytes, verify_generated

from armgen.derive.codegen import outfolder
from armgen.derive.errors import InputError
from armgen.runtime import study_run
from armgen.runtime.cli import main

ROBOT = "two_link_paper"


def err_line(capsys) -> str:
    return one_line(capsys.readouterr().err)


# ---------------------------------------------------------------------------------------------- the user's files
def test_export_keeps_the_users_files_and_folders(tmp_path, capsys):
    out = tmp_path / "E"
    assert main(["export", "--controller", "ctc", "--no-verify", "--out", str(out)]) == 0
    (out / "my_app.c").write_text("int app;\n")
    (out / "build").mkdir()
    (out / "build" / "main.o").write_bytes(b"\x7fELF object")
    assert main(["export", "--controller", "ctc", "--no-verify", "--out", str(out)]) == 0
    assert (out / "my_app.c").read_text() == "int app;\n" and (out / "build" / "main.o").read_bytes() == b"\x7fELF object"
    m = verify_generated(out)  # the export's own manifest.json lists its files and only those
    assert set(m["files"]) == {"paper_ctc.c", "paper_ctc.h", "main.c", "Makefile", "CMakeLists.txt", "README.md"}
    assert m["generator"] == "armgen.derive.export" and m["verification"]["status"] == "unknown"
    assert m["options"] == {"controller": "ctc", "precision": "double", "sample_time": 0.001, "example_seconds": None}


def test_generate_keeps_a_file_the_user_added(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["generate", ROBOT, "--out", str(out)]) == 0
    (out / "wrapper.py").write_text("# mine\n")
    capsys.readouterr()
    assert main(["generate", "two_link_paper_nominal", "--out", str(out)]) == 0
    assert (out / "wrapper.py").read_text() == "# mine\n"
    assert verify_generated(out)["name"] == "two_link_paper_nominal"
    assert not (out / f"{ROBOT}.c").exists()  # armgen's own file of the old set, unchanged: removed, and said so
    assert f"removed armgen's files of the previous set (unchanged since): {ROBOT}.c" in capsys.readouterr().out


def _crafted_manifest(folder, files):
    """A manifest.json whose own checksum matches (anyone can compute it) listing ``files`` (name → sha256)."""
    m = {"format": 1, "name": "x", "generator": "armgen.derive.codegen", "files": files}
    m["manifest_sha256"] = outfolder.manifest_checksum(m)
    (folder / codegen.MANIFEST).write_text(json.dumps(m))


def test_a_crafted_manifest_naming_files_outside_the_folder_touches_none_of_them(tmp_path, capsys):
    out, victim = tmp_path / "g", tmp_path / "victim.txt"
    out.mkdir()
    victim.write_text("the user's")
    sha = outfolder.sha256_file(victim)
    _crafted_manifest(out, {"../victim.txt": sha, str(victim): sha})
    assert main(["generate", ROBOT, "--out", str(out)]) == 2   # its manifest is not armgen's: refused by name
    assert "manifest.json" in err_line(capsys)
    assert main(["generate", ROBOT, "--out", str(out), "--force"]) == 0
    assert victim.read_text() == "the user's" and "victim" not in capsys.readouterr().out
    with pytest.raises(InputError, match="names files outside its folder"):
        _crafted_manifest(out, {"../victim.txt": sha})
        verify_generated(out)


@pytest.mark.parametrize("names", [{"rel": "../victim.txt", "backup": "evil.bak"},
                                   {"rel": "ok.c", "backup": "../victim.txt"},
                                   {"rel": "ok.c", "backup": ".ok.c.armgen-x.bak", "stale": "/abs/victim"}])
def test_a_crafted_journal_is_refused_not_acted_on(names, tmp_path):
    out, victim = tmp_path / "g", tmp_path / "victim.txt"
    out.mkdir()
    victim.write_text("the user's")
    (out / "evil.bak").write_text("attacker's")
    journal = {"armgen_journal": outfolder.JOURNAL_FORMAT, "token": "x",
               "files": {names["rel"]: {"new": "0" * 64, "old": None, "temporary": None, "backup": names["backup"]}},
               "stale": {names["stale"]: "0" * 64} if "stale" in names else {}}
    (out / outfolder.JOURNAL).write_text(json.dumps(journal))
    r = armgen(["generate", ROBOT, "--out", str(out)], cwd=tmp_path)
    assert r.returncode == 2 and "not a journal armgen can read" in one_line(r.stderr)
    assert victim.read_text() == "the user's" and (out / "evil.bak").read_text() == "attacker's"


@pytest.mark.parametrize("command", [["generate", ROBOT], ["export", "--controller", "ctc", "--no-verify"]])
def test_a_users_file_in_the_way_is_refused_by_name_unless_force(command, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "Makefile").write_text("all:\n\techo the user's\n")
    (out / "notes.txt").write_text("keep")
    assert main([*command, "--out", str(out)]) == 2
    line = err_line(capsys)
    assert "Makefile" in line and "--force" in line and "Nothing was written" in line
    assert sorted(p.name for p in out.iterdir()) == ["Makefile", "notes.txt"]
    assert main([*command, "--out", str(out), "--force"]) == 0
    assert "overwrote your files (--force): Makefile" in capsys.readouterr().out
    assert (out / "notes.txt").read_text() == "keep"  # --force overwrites exactly those files, deletes nothing
    verify_generated(out)


def test_an_edited_generated_file_is_the_users(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["generate", ROBOT, "--out", str(out)]) == 0
    c = out / f"{ROBOT}.c"
    c.write_text(c.read_text() + "/* my fix */\n")
    assert main(["generate", ROBOT, "--out", str(out)]) == 2
    assert f"{ROBOT}.c" in err_line(capsys) and "my fix" in c.read_text()
    (out / "manifest.json").write_text((out / "manifest.json").read_text().replace('"format": 1', '"format": 7'))
    assert main(["generate", ROBOT, "--out", str(out)]) == 2  # an edited manifest protects nothing any more
    line = err_line(capsys)
    assert f"{ROBOT}.c" in line and "manifest.json" in line


def test_out_dot_follows_the_same_rules(tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("mine")
    monkeypatch.chdir(work)
    assert main(["export", "--controller", "ctc", "--no-verify", "--out", "."]) == 0
    assert main(["export", "--controller", "ctc", "--no-verify", "--out", "."]) == 0  # again: its own files replaced
    assert main(["generate", ROBOT, "--out", "."]) == 0
    assert (work / "notes.txt").read_text() == "mine"
    verify_generated(work)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]  # nothing beside it (no ..old-*)
    assert not [p for p in work.iterdir() if p.name.startswith(".")]


def test_a_folder_in_the_place_of_a_file_is_refused_even_with_force(tmp_path, capsys):
    out = tmp_path / "o"
    (out / "README.md").mkdir(parents=True)
    assert main(["generate", ROBOT, "--out", str(out), "--force"]) == 2
    assert "README.md/" in err_line(capsys)
    assert [p.name for p in out.iterdir()] == ["README.md"]


# ---------------------------------------------------------------------------------------------- atomicity
OLD = {"a.c": b"old a\n", "b.c": b"old b\n", "Makefile": b"old make\n"}
NEW = {"b.c": b"new b\n", "c.c": b"new c\n", "Makefile": b"new make\n"}


def manifest(files):
    return manifest_bytes({"format": 1, "name": "t", "files": {k: outfolder.sha256_bytes(v)
                                                                       for k, v in files.items()}})


def old_folder(path):
    outfolder.write_owned(path, OLD, manifest(OLD))
    (path / "notes.txt").write_text("the user's")
    (path / "sub").mkdir()
    (path / "sub" / "x.o").write_bytes(b"object")
    return snapshot(path)


def count_steps(monkeypatch, fail_at=None, error=OSError):
    """Count every change write_owned makes to the folder; raise ``error`` at change number ``fail_at``."""
    calls = []
    for name in ("_write_bytes", "_link", "_replace", "_unlink"):
        real = getattr(outfolder, name)

        def step(*args, _real=real, _name=name):
            calls.append(_name)
            if len(calls) == fail_at:
                raise error(5, "simulated failure") if error is OSError else error()
            return _real(*args)
        monkeypatch.setattr(outfolder, name, step)
    return calls


def new_set(path):
    return {**NEW, "manifest.json": manifest(NEW), "notes.txt": b"the user's", "sub": "dir", "sub/x.o": b"object"}


def test_interrupted_at_every_change_the_folder_keeps_the_old_set(tmp_path, monkeypatch):
    template = tmp_path / "template"
    before = old_folder(template)
    with monkeypatch.context() as m:
        calls = count_steps(m)
        shutil.copytree(template, tmp_path / "count")
        outfolder.write_owned(tmp_path / "count", NEW, manifest(NEW))
    assert snapshot(tmp_path / "count") == new_set(tmp_path / "count")
    commit = [i for i, c in enumerate(calls, 1) if c == "_replace"][-1]  # manifest.json renamed in last
    for k in range(1, len(calls) + 1):
        folder = tmp_path / f"k{k}"
        shutil.copytree(template, folder)
        with monkeypatch.context() as m:
            count_steps(m, fail_at=k)
            with pytest.raises(OSError, match="simulated"):
                outfolder.write_owned(folder, NEW, manifest(NEW))
        if k <= commit:  # before the commit: rolled back to the old set, byte for byte
            assert snapshot(folder) == before, k
        else:  # after it: the new set is in; the journal tells readers, the next write finishes
            assert outfolder.pending_update(folder), k
            outfolder.write_owned(folder, NEW, manifest(NEW))
            assert snapshot(folder) == new_set(folder), k


def test_a_hard_crash_at_every_change_leaves_a_described_mix_that_the_next_write_finishes(tmp_path, monkeypatch):
    template = tmp_path / "template"
    old_folder(template)
    with monkeypatch.context() as m:
        calls = count_steps(m)
        shutil.copytree(template, tmp_path / "count")
        outfolder.write_owned(tmp_path / "count", NEW, manifest(NEW))
        n = len(calls)
    for k in range(2, n + 1):  # change 1 is the journal itself: a crash there changes nothing
        folder = tmp_path / f"k{k}"
        shutil.copytree(template, folder)
        with monkeypatch.context() as m:
            m.setattr(outfolder, "_roll_back", lambda *a: None)  # SIGKILL: no Python cleanup runs
            count_steps(m, fail_at=k)
            with pytest.raises(OSError):
                outfolder.write_owned(folder, NEW, manifest(NEW))
        journal = json.loads((folder / outfolder.JOURNAL).read_text())
        for rel, entry in journal["files"].items():  # every file is its old or its new version (or absent/new)
            p = folder / rel
            sha = outfolder.sha256_file(p) if p.exists() else None
            assert sha in (entry["old"], entry["new"]), (k, rel)
        with pytest.raises(InputError, match="interrupted"):
            verify_generated(folder)
        assert (folder / "notes.txt").read_text() == "the user's"
        outfolder.write_owned(folder, NEW, manifest(NEW))
        assert snapshot(folder) == new_set(folder), k


def test_the_loader_refuses_an_edited_or_half_updated_folder(tmp_path):
    out = tmp_path / "g"
    assert main(["generate", ROBOT, "--out", str(out)]) == 0

    def load():
        spec = importlib.util.spec_from_file_location("loader_under_test", out / f"{ROBOT}_loader.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    assert load().P_LAYOUTS[ROBOT]["names"]  # an intact folder loads
    c = out / f"{ROBOT}.c"
    text = c.read_text()
    c.write_text(text.replace("1.5000000000000000e+00", "1.6000000000000000e+00", 1))
    with pytest.raises(RuntimeError, match=rf"{ROBOT}\.c was edited"):
        load()
    c.write_text(text)
    (out / outfolder.JOURNAL).write_text("{}")
    with pytest.raises(RuntimeError, match="interrupted"):
        load()
    (out / outfolder.JOURNAL).unlink()
    m = out / "manifest.json"
    m.write_text(m.read_text().replace('"values": [', '"values": [9.0, ', 1))
    with pytest.raises(RuntimeError, match="manifest.json was edited"):
        load()


def test_check_verifies_a_generated_folder(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["generate", ROBOT, "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["check", str(out)]) == 0
    assert "6 files match manifest.json" in capsys.readouterr().out
    (out / "Makefile").write_text("edited")
    assert main(["check", str(out)]) == 2
    assert "'Makefile' was edited" in err_line(capsys)


# ---------------------------------------------------------------------------------------------- paths, before computing
@pytest.fixture
def nothing_computed(monkeypatch):
    """Fail the test if a command gets as far as deriving, exporting or simulating."""
    def never(*a, **k):
        raise AssertionError("the command computed before checking its output path")
    from armgen.derive.codegen import export
    from armgen.derive.codegen import function_sets
    monkeypatch.setattr(function_sets, "robot_function_set", never)
    monkeypatch.setattr(function_sets, "study_function_set", never)
    from armgen.runtime.sampled import law, verify_export
    for module in (export, verify_export, law):  # where the name is used: they import it
        monkeypatch.setattr(module, "render_export", never)
    monkeypatch.setattr(study_run, "run_scheme", never)
    monkeypatch.setattr(study_run, "run_schemes", never)
    from armgen.runtime.sweep import run as sweep_run
    monkeypatch.setattr(sweep_run, "run_sweep", never)


def test_the_guard_fires_when_a_command_computes(nothing_computed, tmp_path):
    """The guard below is real: on a usable --out, each computing path trips it."""
    import armgen
    with pytest.raises(AssertionError, match="computed before"):
        armgen.export("ffc", tmp_path / "ok", verify=False)
    with pytest.raises(AssertionError, match="computed before"):
        armgen.generate("two_link_paper", out=tmp_path / "gen")
    with pytest.raises(AssertionError, match="computed before"):
        armgen.load_study("paper").simulate("ffc", out=tmp_path / "sim")
    with pytest.raises(AssertionError, match="computed before"):
        armgen.sweep("paper_design_coarse", tmp_path / "sweep")


def bad_paths(tmp_path):
    (tmp_path / "a_file").write_text("x")
    return {"existing-file": (tmp_path / "a_file", "exists and is not a folder"),
            "under-a-file": (tmp_path / "a_file" / "sub", "a_file exists and is not a folder"),
            "name-too-long": (tmp_path / ("n" * 300), "above the file system's limit of 255")}


COMMANDS = {"generate": ["generate", ROBOT], "generate-study": ["generate", "--study", "paper"],
            "export": ["export", "--controller", "ffc"], "simulate": ["simulate", "--scheme", "ffc"],
            "table1": ["table1"], "sweep": ["sweep", "paper_design_coarse"]}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_bad_out_is_one_line_exit_2_before_anything_is_computed(command, tmp_path, capsys, nothing_computed):
    for why, (path, words) in bad_paths(tmp_path).items():
        assert main([*COMMANDS[command], "--out", str(path)]) == 2, why
        line = err_line(capsys)
        assert line.startswith("armgen: error: field '--out'") and words in line, (why, line)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_empty_out_is_refused_not_the_current_folder(command, tmp_path, monkeypatch, capsys, nothing_computed):
    monkeypatch.chdir(tmp_path)
    assert main([*COMMANDS[command], "--out", ""]) == 2
    line = err_line(capsys)
    assert line.startswith("armgen: error: field '--out'") and "is empty" in line, line
    assert list(tmp_path.iterdir()) == []


def test_a_read_only_or_uncreatable_out_is_refused_also_for_root(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        for out, words in ((ro, "is not writable (read-only folder)"), (ro / "new" / "deeper", "ro is not writable")):
            r = armgen(["export", "--controller", "ctc", "--out", str(out)], cwd=tmp_path, unprivileged=True)
            assert r.returncode == 2 and words in one_line(r.stderr), r.stderr
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("kind", ["fifo", "symlink", "folder"])
def test_json_refuses_special_files_and_links_before_computing(kind, tmp_path, capsys, nothing_computed):
    target = tmp_path / "target.json"
    target.write_text("the user's")
    path = tmp_path / "j"
    {"fifo": lambda: os.mkfifo(path), "symlink": lambda: path.symlink_to(target), "folder": path.mkdir}[kind]()
    assert main(["table1", "--out", str(tmp_path / "o"), "--json", str(path)]) == 2
    line = err_line(capsys)
    assert "field '--json'" in line and {"fifo": "special file", "symlink": "symbolic link", "folder": "is a folder"}[kind] in line
    assert target.read_text() == "the user's" and not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", [["table1"], ["simulate", "--scheme", "uncompensated"]])
def test_a_link_in_a_results_place_is_refused_before_computing(command, tmp_path, capsys, nothing_computed):
    target = tmp_path / "target.csv"
    target.write_text("the user's")
    out = tmp_path / "o"
    out.mkdir()
    (out / "uncompensated.csv").symlink_to(target)
    assert main([*command, "--out", str(out)]) == 2
    line = err_line(capsys)
    assert "field '--out'" in line and "symbolic link" in line and "uncompensated.csv" in line
    assert target.read_text() == "the user's"


def test_json_dash_writes_the_json_to_standard_output(tmp_path, capsys):
    (tmp_path / "small.toml").write_text(SMALL_STUDY.replace('["uncompensated", "fbc", "ffc"]', '["uncompensated"]'))
    assert main(["table1", "--study", str(tmp_path / "small.toml"), "--interpreted", "--quiet", "--out",
                 str(tmp_path / "o"), "--json", "-"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)  # standard output holds the JSON alone; the tables went to stderr
    assert summary["settings"]["study"] == "small" and "Ep" in summary["schemes"]["uncompensated"]
    assert "Table 1 (this run)" in captured.err and not (tmp_path / "-").exists()


# ---------------------------------------------------------------------------------------------- results
def test_a_failed_run_never_replaces_a_good_result(tmp_path, monkeypatch, capsys):
    study = tmp_path / "small.toml"
    study.write_text(SMALL_STUDY)
    out = tmp_path / "o"
    args = ["simulate", "--study", str(study), "--scheme", "uncompensated", "--interpreted", "--quiet", "--out", str(out)]
    assert main(args) == 0
    good = (out / "uncompensated.csv").read_bytes()
    real = study_run.loop_functions
    monkeypatch.setattr(study_run, "loop_functions",
                        lambda s, scheme, **kw: (lambda loop: loop._replace(rhs=poisoned(loop.closed_loop)))(
                            real(s, scheme, compiled=False)))
    assert main(args) == 1
    captured = capsys.readouterr()
    assert (out / "uncompensated.csv").read_bytes() == good  # the good result keeps its name and bytes
    partial = (out / "uncompensated.partial.csv").read_text().splitlines()
    assert 150 < len(partial) < len(good.splitlines()) and (out / "uncompensated.partial.png").stat().st_size > 1000
    assert str(out / "uncompensated.partial.csv") in one_line(captured.err)


def test_a_failed_table1_never_replaces_a_good_json(tmp_path, monkeypatch, capsys):
    study = tmp_path / "small.toml"
    study.write_text(SMALL_STUDY)
    good = tmp_path / "good.json"
    good.write_text('{"a good": "earlier result"}\n')
    real = study_run.loop_functions
    monkeypatch.setattr(study_run, "loop_functions",  # fbc's right-hand side turns NaN: that scheme fails
                        lambda s, scheme, **kw: (lambda loop: loop._replace(
                            rhs=poisoned(loop.closed_loop) if scheme == "fbc" else loop.rhs))(
                            real(s, scheme, compiled=False)))
    args = ["table1", "--study", str(study), "--interpreted", "--quiet", "--out", str(tmp_path / "o"), "--json", str(good)]
    assert main(args) == 1
    out = capsys.readouterr().out
    assert good.read_text() == '{"a good": "earlier result"}\n'
    partial = json.loads((tmp_path / "good.partial.json").read_text())
    assert "error" in partial["schemes"]["fbc"] and "Ep" in partial["schemes"]["ffc"]
    assert f"JSON to {tmp_path / 'good.partial.json'}" in out


# ---------------------------------------------------------------------------------------------- signals
@pytest.mark.parametrize("sig, word", [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "terminated")])
def test_a_signal_while_files_are_renamed_in_is_held_until_the_set_is_complete(sig, word, tmp_path, monkeypatch,
                                                                                capsys):
    out = tmp_path / "g"
    assert main(["generate", ROBOT, "--out", str(out)]) == 0
    real, calls = outfolder._replace, []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            os.kill(os.getpid(), sig)
        real(src, dst)

    monkeypatch.setattr(outfolder, "_replace", replace)
    assert main(["generate", "two_link_paper_nominal", "--out", str(out)]) == 1
    assert err_line(capsys) == f"armgen: {word}"
    assert verify_generated(out)["name"] == "two_link_paper_nominal"  # the whole new set, then the signal
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_sigterm_while_a_figure_is_written_leaves_no_temporary_file(tmp_path, monkeypatch, capsys):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    study = tmp_path / "small.toml"
    study.write_text(SMALL_STUDY)
    monkeypatch.setattr(FigureCanvasAgg, "draw", lambda self, *a, **k: (os.kill(os.getpid(), signal.SIGTERM),
                                                                         time.sleep(5)))
    from armgen.runtime import figure_process
    monkeypatch.setattr(figure_process, "prestart", lambda: None)   # the figure drawn in this process
    monkeypatch.setattr(figure_process, "painter", lambda: None)
    assert main(["simulate", "--study", str(study), "--scheme", "uncompensated", "--interpreted", "--quiet",
                 "--out", str(tmp_path / "o")]) == 1
    assert err_line(capsys) == "armgen: terminated"
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["uncompensated.csv"]  # no .png.tmp left


def test_sigterm_during_a_build_kills_the_compiler_and_leaves_no_temporary_file(tmp_path):
    cc, pids = hanging_compiler(tmp_path)
    (tmp_path / "small.toml").write_text(SMALL_STUDY)
    import subprocess
    import sys
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from armgen.runtime.cli import entry; entry()",
                             "simulate", "--study", "small.toml", "--scheme", "uncompensated", "--out", "o"],
                            cwd=tmp_path, env={**os.environ, "CC": str(cc), "ARMGEN_CACHE": str(tmp_path / "cache")},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    # the robots' kernels compile several units at once: each running compiler writes two pids
    while not (pids.exists() and len(pids.read_text().split()) >= 2) and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and one_line(err) == "armgen: terminated", err
    compiler = [int(p) for p in pids.read_text().split()]
    for _ in range(100):
        if not any(running(p) for p in compiler):
            break
        time.sleep(0.05)
    assert not any(running(p) for p in compiler)  # the compiler and its child: the whole group is gone
    assert not [p for p in tmp_path.rglob("*") if "tmp" in p.name]


# ---------------------------------------------------------------------------------------------- sweep folders
ONE_POINT = 'schemes = ["fbc"]\ngrid = [ { name = "epsilon", values = [20.0] } ]\n'


def _sweep_files(out):
    return {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}


def test_a_sweep_refuses_the_users_files_by_name_before_any_run(tmp_path, capsys, nothing_computed):
    from sweep_helpers import write_small
    path, out = write_small(tmp_path, ONE_POINT), tmp_path / "out"
    out.mkdir()
    for name in ("results.csv", "points.csv", "best_study.toml", "notes.txt"):
        (out / name).write_text(f"the user's {name}")
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    line = err_line(capsys)
    assert "results.csv, points.csv, best_study.toml" in line and "--force" in line and "notes.txt" not in line
    assert _sweep_files(out) == {n: f"the user's {n}".encode() for n in
                                 ("results.csv", "points.csv", "best_study.toml", "notes.txt")}


@pytest.mark.parametrize("kind", ["symlink", "device-link", "fifo", "folder", "parts-file", "parts-link",
                                  "out-device", "out-link-to-device"])
def test_a_sweep_refuses_links_devices_and_folders_in_its_files_places_even_with_force(kind, tmp_path, capsys,
                                                                                       nothing_computed):
    from sweep_helpers import write_small
    path, out = write_small(tmp_path, ONE_POINT), tmp_path / "out"
    out.mkdir()
    target = tmp_path / "elsewhere.csv"
    target.write_text("the user's")
    place, words = out / "results.csv", "results.csv is "
    if kind == "symlink":
        place.symlink_to(target)
    elif kind == "device-link":
        place.symlink_to("/dev/null")
    elif kind == "fifo":
        os.mkfifo(place)
    elif kind == "folder":
        place.mkdir()
    elif kind == "parts-file":
        (out / "parts").write_text("the user's")
        words = "parts is a file"
    elif kind == "parts-link":
        (out / "parts").symlink_to(tmp_path)
        words = "parts is a symbolic link"
    elif kind == "out-device":
        out, words = "/dev/null", "exists and is not a folder"
    else:
        (tmp_path / "o").symlink_to("/dev/null")
        out, words = tmp_path / "o", "exists and is not a folder"
    before = sorted(os.listdir(tmp_path / "out"))
    assert main(["sweep", str(path), "--out", str(out), "--quiet", "--force"]) == 2
    line = err_line(capsys)
    assert line.startswith("armgen: error: field '--out'") and words in line, line
    assert sorted(os.listdir(tmp_path / "out")) == before and target.read_text() == "the user's"


def test_a_sweep_folder_is_owned_resumed_adopted_and_another_sweeps_refused(tmp_path, capsys):
    from sweep_helpers import write_small
    path, out = write_small(tmp_path, ONE_POINT), tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("the user's")
    (out / "notes.txt").write_text("keep")
    assert main(["sweep", str(path), "--out", str(out), "--quiet", "--workers", "1", "--force"]) == 0
    text = capsys.readouterr().out
    assert "2 runs: 0 already done, 2 computed now" in text and "overwrote your files (--force): results.csv" in text
    assert (out / "notes.txt").read_text() == "keep" and (out / "results.csv").read_text().startswith("run_id,")
    manifest = json.loads((out / "manifest.json").read_text())
    assert outfolder.manifest_intact(manifest) and manifest["generator"] == "armgen.runtime.sweep"
    assert set(manifest["files"]) == {"sweep.json", "results.parquet", "results.csv", "points.csv", "tradeoff.png",
                                      "best_study.toml"}
    assert all(outfolder.sha256_file(out / n) == sha for n, sha in manifest["files"].items())
    parts = sorted(p.name for p in (out / "parts").iterdir())
    # rerun: its own folder, resumed (nothing computed, so no cluster)
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 0
    assert "2 runs: 2 already done, 0 computed now" in capsys.readouterr().out
    # another sweep (another grid) is refused by name (and at the end, with --force, keeps the parts)
    other = write_small(tmp_path, ONE_POINT.replace("20.0", "30.0"), name="other.toml")
    assert main(["sweep", str(other), "--out", str(out), "--quiet"]) == 2
    line = err_line(capsys)
    assert "holds the results of another sweep" in line and str(path) in line and "results.csv" in line
    # a folder written before sweeps kept a manifest: adopted when its sweep.json is this sweep's
    (out / "manifest.json").unlink()
    report = dict(_sweep_files(out))
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 0
    assert "2 already done" in capsys.readouterr().out and (out / "manifest.json").is_file()
    assert {n: b for n, b in _sweep_files(out).items() if n != "manifest.json"} == report  # same sweep, same files
    (out / "manifest.json").unlink()
    sweep_json = json.loads((out / "sweep.json").read_text())
    (out / "sweep.json").write_text(json.dumps({**sweep_json, "fingerprint": "0" * 16}))
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    assert "holds the results of another sweep" in err_line(capsys)
    assert sorted(p.name for p in (out / "parts").iterdir()) == parts and (out / "notes.txt").read_text() == "keep"
    assert main(["sweep", str(other), "--out", str(out), "--quiet", "--workers", "1", "--force"]) == 0
    assert "2 runs: 1 already done, 1 computed now" in capsys.readouterr().out  # the reference run is shared
    assert set(parts) < {p.name for p in (out / "parts").iterdir()} and (out / "notes.txt").read_text() == "keep"
    assert json.loads((out / "sweep.json").read_text())["source"] == str(other)


# ---------------------------------------------------------------------------------------------- files armgen reads
def _generated(tmp_path, name="g"):
    out = tmp_path / name
    codegen.generate(out, [_small_function()], name="small")
    return out


def _small_function():
    import casadi as ca
    x = ca.SX.sym("x", 2)
    return ca.Function("small_f", [x], [2 * x])


@pytest.mark.parametrize("kind", ["zero-link", "fifo"])
def test_check_refuses_a_manifest_that_is_a_device_or_a_fifo_at_once(kind, tmp_path):
    out = _generated(tmp_path)
    (out / "manifest.json").unlink()
    if kind == "fifo":
        os.mkfifo(out / "manifest.json")
    else:
        (out / "manifest.json").symlink_to("/dev/zero")
    t0 = time.monotonic()
    r = armgen(["check", str(out)], cwd=tmp_path, timeout=60, memory_mb=1500)
    assert r.returncode == 2, r.stderr
    words = "a FIFO" if kind == "fifo" else "a character device"
    assert f"is {words}, not a regular file" in one_line(r.stderr) and "manifest.json" in r.stderr
    assert time.monotonic() - t0 < 30


def test_a_listed_file_that_is_a_fifo_is_named_as_such_not_missing(tmp_path):
    out = _generated(tmp_path)
    (out / "Makefile").unlink()
    os.mkfifo(out / "Makefile")
    with pytest.raises(InputError, match=r"Makefile: is a FIFO, not a regular file"):
        verify_generated(out)


@pytest.mark.parametrize("what", ["robot", "study", "sweep"])
def test_a_fifo_input_file_is_not_a_regular_file_not_not_found(what, tmp_path, capsys):
    fifo = tmp_path / f"{what}.toml"
    os.mkfifo(fifo)
    args = {"robot": ["check", str(fifo)], "study": ["simulate", "--scheme", "ffc", "--study", str(fifo), "--out", str(tmp_path / "o")],
            "sweep": ["sweep", str(fifo), "--out", str(tmp_path / "o")]}[what]
    assert main(args) == 2
    line = err_line(capsys)
    assert f"{fifo}: is a FIFO, not a regular file" in line and "not found" not in line, line


def test_dev_stdin_is_refused_by_name(tmp_path):
    r = armgen(["check", "/dev/stdin"], cwd=tmp_path, stdin=subprocess.PIPE, timeout=60)
    assert r.returncode == 2 and "/dev/stdin: is a FIFO, not a regular file" in one_line(r.stderr), r.stderr


def test_a_fifo_urdf_named_by_a_wrapper_is_named_as_such(tmp_path, capsys):
    os.mkfifo(tmp_path / "arm.urdf")
    (tmp_path / "arm.toml").write_text('urdf = "arm.urdf"\n')
    assert main(["check", str(tmp_path / "arm.toml")]) == 2
    assert "arm.urdf: is a FIFO, not a regular file" in err_line(capsys)


@pytest.mark.parametrize("what", ["robot", "manifest"])
def test_a_file_above_10_mb_is_refused_by_its_size(what, tmp_path, capsys):
    if what == "robot":
        path = tmp_path / "huge.toml"
    else:
        out = _generated(tmp_path)
        path = out / "manifest.json"
        path.unlink()
    with open(path, "wb") as fh:  # sparse: nothing is written but the size
        fh.truncate(10 * 1024 * 1024 + 1)
    assert main(["check", str(path if what == "robot" else path.parent)]) == 2
    assert "is 10485761 bytes, above the 10 MB a" in err_line(capsys)


def test_read_bounded_reads_no_more_than_its_limit_plus_one(tmp_path):
    from armgen.derive.files import read_bounded
    path = tmp_path / "f"
    path.write_bytes(b"x" * 100)
    assert read_bounded(path, 100) == b"x" * 100
    with pytest.raises(InputError, match="is 100 bytes, above the"):
        read_bounded(path, 99)
    with pytest.raises(InputError, match="is above the"):  # a file whose size says 0 (procfs): read, bounded
        read_bounded("/proc/self/status", 10)


# ---------------------------------------------------------------------------------------------- paths a manifest names
@pytest.mark.parametrize("source", ["/etc/passwd", "../evil.c", "unlisted.c"])
def test_library_sources_outside_the_folder_or_unlisted_are_refused(source, tmp_path, monkeypatch):
    from armgen.runtime import compiled
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    out = _generated(tmp_path)
    (tmp_path / "evil.c").write_text("int small_f = 1;\n")
    (out / "unlisted.c").write_text("int small_f = 1;\n")
    m = json.loads((out / "manifest.json").read_text())
    m["library"]["sources"] = [source]
    m["manifest_sha256"] = outfolder.manifest_checksum(m)
    (out / "manifest.json").write_text(json.dumps(m))
    words = "which its 'files' table does not list" if source == "unlisted.c" else "names files outside its folder"
    with pytest.raises(InputError, match=words):
        compiled.load_folder(out, verbose=False)
    assert not (tmp_path / "cache").exists()  # nothing compiled


# ---------------------------------------------------------------------------------------------- stale libraries
LOAD_SCRIPT = """
import importlib.util, sys
spec = importlib.util.spec_from_file_location("loader", sys.argv[1])
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)
try:
    print(float(mod.load()["two_link_paper_mass"]([0.0, 0.0])[0, 0]))
except mod.FolderMismatch as exc:
    print("refused:", exc)
"""


# D(0)[0, 0] = (m1 + m2) r1² + m2 r2² + 2 m2 r1 r2 with r1 = 1 m, r2 = 0.8 m, m1 = 1 kg and m2 = 1.5 kg or 9 kg
D11_LIGHT = (1.0 + 1.5) * 1.0 + 1.5 * 0.64 + 2 * 1.5 * 0.8
D11_HEAVY = (1.0 + 9.0) * 1.0 + 9.0 * 0.64 + 2 * 9.0 * 0.8


def _heavy_robot(tmp_path):
    from armgen.derive.mechanics.locate import shipped_robot_path
    text = shipped_robot_path(ROBOT).read_text()
    assert text.count("mass = 1.5 ") == 1
    (tmp_path / "heavy.toml").write_text(text.replace("mass = 1.5 ", "mass = 9.0 "))
    return tmp_path / "heavy.toml"


def _run_loader(out):
    import sys
    r = subprocess.run([sys.executable, "-c", LOAD_SCRIPT, str(out / f"{ROBOT}_loader.py")], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_a_folder_regenerated_with_other_parameters_refuses_its_old_library(tmp_path, capsys):
    out = tmp_path / "G"
    assert main(["generate", ROBOT, "--out", str(out)]) == 0
    subprocess.run(["make", "-C", str(out)], check=True, capture_output=True, timeout=300)
    assert float(_run_loader(out)) == pytest.approx(D11_LIGHT)
    assert main(["generate", str(_heavy_robot(tmp_path)), "--out", str(out)]) == 0
    assert _run_loader(out) == f"refused: lib{ROBOT}.so was built from other sources: run make in {out}"
    capsys.readouterr()
    assert main(["check", str(out)]) == 2
    assert f"lib{ROBOT}.so was built from other sources: run make" in err_line(capsys)
    subprocess.run(["make", "-C", str(out)], check=True, capture_output=True, timeout=300)
    assert float(_run_loader(out)) == pytest.approx(D11_HEAVY)
    assert main(["check", str(out)]) == 0


def test_the_build_id_is_the_sources_hash_without_its_own_line(tmp_path):
    out = _generated(tmp_path)
    m = verify_generated(out)
    c, h = (out / "small.c").read_bytes(), (out / "small.h").read_bytes()
    line = f'const char* small_build_id(void) {{ return "{m["library"]["build_id"]}"; }}\n'.encode()
    assert c.count(line) == 1 and b"const char* small_build_id(void);" in h
    expected = outfolder.sha256_bytes(b"small.c\0" + c.replace(line, b"") + b"\0small.h\0" + h + b"\0")
    assert m["library"]["build_id"] == expected
    assert outfolder.sha256_file(out / "small.c") == outfolder.sha256_file(_generated(tmp_path, "again") / "small.c")


def test_load_folder_refuses_a_cached_library_of_other_sources_with_a_matching_record(paper_functions, tmp_path):
    import sys
    cache = tmp_path / "cache"
    light, heavy = tmp_path / "light", tmp_path / "heavy"
    from armgen.derive.mechanics.dynamics import build_functions
    from armgen.derive.mechanics.robot import load_robot
    codegen.generate(light, list(paper_functions.functions.values()), name=ROBOT)
    codegen.generate(heavy, list(build_functions(load_robot(_heavy_robot(tmp_path))).functions.values()), name=ROBOT)
    env = {**os.environ, "ARMGEN_CACHE": str(cache)}
    script = ("import sys; from armgen.runtime.compiled import load_folder\n"
              "from armgen.derive.errors import BuildError\n"
              "try:\n    print(float(load_folder(sys.argv[1], verbose=False)['two_link_paper_mass']([0, 0])[0, 0]))\n"
              "except BuildError as exc:\n    print('refused:', exc)\n")
    run = lambda folder: subprocess.run([sys.executable, "-c", script, str(folder)], env=env, capture_output=True,
                                        text=True, timeout=300).stdout.strip()
    assert float(run(light)) == pytest.approx(D11_LIGHT) and float(run(heavy)) == pytest.approx(D11_HEAVY)
    lib_of = {}
    for p in cache.iterdir():
        record = json.loads((p / "build.json").read_text())
        lib_of[record["sources"][f"{ROBOT}.c"]] = p
    heavy_entry = lib_of[outfolder.sha256_file(heavy / f"{ROBOT}.c")]
    light_entry = lib_of[outfolder.sha256_file(light / f"{ROBOT}.c")]
    poisoned = heavy_entry / f"lib{ROBOT}.so"
    poisoned.unlink()
    shutil.copy(light_entry / f"lib{ROBOT}.so", poisoned)  # the light library, under a record that matches it
    record = json.loads((heavy_entry / "build.json").read_text())
    record["library_sha256"] = outfolder.sha256_file(poisoned)
    (heavy_entry / "build.json").write_text(json.dumps(record))
    line = run(heavy)
    assert line.startswith(f"refused: {poisoned} was built from other sources than {heavy}'s"), line


RELOAD_SCRIPT = """
import importlib.util, subprocess, sys
def loader():
    spec = importlib.util.spec_from_file_location("loader", sys.argv[1] + "/two_link_paper_loader.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
print(float(loader().load()["two_link_paper_mass"]([0.0, 0.0])[0, 0]))
from armgen.runtime.cli import main
assert main(["generate", sys.argv[2], "--out", sys.argv[1]]) == 0
subprocess.run(["make", "-C", sys.argv[1]], check=True, capture_output=True)
mod = loader()
try:
    mod.load()
except mod.FolderMismatch as exc:
    print("refused:", exc)
"""


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_the_loader_says_restart_when_this_process_holds_the_old_build(tmp_path, capsys):
    import sys
    out = tmp_path / "G"
    assert main(["generate", ROBOT, "--out", str(out)]) == 0
    subprocess.run(["make", "-C", str(out)], check=True, capture_output=True, timeout=300)
    r = subprocess.run([sys.executable, "-c", RELOAD_SCRIPT, str(out), str(_heavy_robot(tmp_path))],
                       capture_output=True, text=True, timeout=300)
    lines = r.stdout.strip().splitlines()
    assert r.returncode == 0 and float(lines[0]) == pytest.approx(D11_LIGHT), r.stderr
    assert lines[-1] == (f"refused: lib{ROBOT}.so was rebuilt, but this Python process still has its earlier build "
                         "loaded (a library cannot be loaded twice): restart Python")
    assert float(_run_loader(out)) == pytest.approx(D11_HEAVY)  # a new process loads the new build

"""Reliability, the build cache: relative paths, corrupted entries, read-only caches (as root too), the
notice shown once by the CLI (issue #17)."""

import json
import logging
import textwrap

import numpy as np
import pytest
from hostile import one_line, unprivileged_prefix
from sweep_helpers import SMALL_STUDY

from armgen.derive.codegen import folder as codegen
from armgen.derive.errors import BuildError, InputError
from armgen.runtime import compiled
from armgen.runtime.cli import main

ROBOT = "two_link_paper"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv("ARMGEN_CACHE", str(root))
    return root


def mass_function(paper_functions):
    return paper_functions.functions[f"{ROBOT}_mass"]


def entry_of(root, tag):
    (entry,) = [p for p in root.iterdir() if p.name.startswith(f"{tag}-")]
    return entry


def damage(path, data: bytes):
    """Give ``path`` new contents in a new inode: this process may still have the old library mapped (writing
    into it in place would pull the pages from under the running code: SIGBUS)."""
    path.unlink()
    path.write_bytes(data)


def assert_equal_to_memory(fns, paper_functions, rng):
    q = rng.uniform(-1, 1, 2)
    a, b = np.array(fns[f"{ROBOT}_mass"](q)), np.array(paper_functions["mass"](q))
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))


def test_a_relative_cache_path_is_made_absolute(paper_functions, tmp_path, monkeypatch, rng):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ARMGEN_CACHE", "relcache")
    assert compiled.cache_dir() == tmp_path / "relcache"
    fns = compiled.load_compiled([mass_function(paper_functions)], "rel_mass", verbose=False)  # cc1 found its C
    assert_equal_to_memory(fns, paper_functions, rng)
    assert entry_of(tmp_path / "relcache", "rel_mass").is_dir()
    monkeypatch.delenv("ARMGEN_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", "xdg")
    assert compiled.cache_dir() == tmp_path / "xdg" / "armgen"


@pytest.mark.parametrize("kind", ["truncated", "emptied", "c-edited-so-deleted", "record-edited"])
def test_a_corrupted_entry_is_rebuilt_from_fresh_sources_never_loaded(kind, paper_functions, cache, caplog, rng):
    tag = f"mass_{kind.replace('-', '_')}"
    compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)
    entry = entry_of(cache, tag)
    lib, c = entry / f"lib{tag}.so", entry / f"{tag}.c"
    fresh_c, good_lib = c.read_bytes(), lib.read_bytes()
    if kind == "truncated":
        damage(lib, good_lib[: len(good_lib) // 2])
    elif kind == "emptied":
        damage(lib, b"")
    elif kind == "c-edited-so-deleted":  # rebuilt from this C, it would compute other numbers
        lib.unlink()
        c.write_text(c.read_text().replace("1.5000000000000000e+00", "1.6000000000000000e+00"))
        assert c.read_bytes() != fresh_c
    else:
        record = json.loads((entry / "build.json").read_text())
        record["library_sha256"] = "0" * 64
        (entry / "build.json").write_text(json.dumps(record))
    with caplog.at_level(logging.WARNING, logger="armgen"):
        fns = compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)
    notices = [r for r in caplog.records if r.name == "armgen"]
    assert len(notices) == 1 and "does not match its record" in notices[0].getMessage()
    assert c.read_bytes() == fresh_c  # rebuilt from freshly generated sources
    assert_equal_to_memory(fns, paper_functions, rng)
    record = json.loads((entry / "build.json").read_text())
    assert record["library_sha256"] == codegen.sha256_file(lib)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="armgen"):
        compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)
    assert not caplog.records  # now it matches: loaded as it is, nothing said


def test_load_folder_rebuilds_a_truncated_library(paper_functions, cache, tmp_path, caplog, rng):
    out = tmp_path / "gen"
    codegen.generate(out, list(paper_functions.functions.values()), name=ROBOT)
    compiled.load_folder(out, verbose=False)
    lib = entry_of(cache, ROBOT) / f"lib{ROBOT}.so"
    damage(lib, lib.read_bytes()[:1000])
    with caplog.at_level(logging.WARNING, logger="armgen"):
        fns = compiled.load_folder(out, verbose=False)
    assert len(caplog.records) == 1 and "truncated" in caplog.records[0].getMessage()
    assert_equal_to_memory(fns, paper_functions, rng)


def test_the_cli_shows_the_notice_once_on_stderr(tmp_path, cache, capsys):
    study = tmp_path / "small.toml"
    study.write_text(SMALL_STUDY)
    args = ["simulate", "--study", str(study), "--scheme", "uncompensated", "--out", str(tmp_path / "o"), "--quiet"]
    assert main(args) == 0
    (lib,) = cache.rglob("libsmall_uncompensated.so")
    damage(lib, b"\x7fELF" + b"\0" * 100)
    assert main(args) == 0
    err = capsys.readouterr().err
    assert err.count("armgen: warning: build cache entry") == 1 and "Traceback" not in err


@pytest.mark.parametrize("value", ["nan", "inf", "0", "-5", "1e9", "soon"])
def test_a_bad_compiler_timeout_is_an_input_error(value, monkeypatch):
    monkeypatch.setenv("ARMGEN_CC_TIMEOUT", value)
    with pytest.raises(InputError, match=r"ARMGEN_CC_TIMEOUT must be a number of seconds in \(0, 86400\]"):
        compiled.compile_timeout()


SCRIPT = textwrap.dedent("""
    import logging, sys
    logging.basicConfig(level=logging.INFO)  # a library user shows armgen's notices (the CLI does it itself)
    from armgen.derive.mechanics.dynamics import build_functions
    from armgen.derive.errors import ArmgenError
    from armgen.derive.mechanics.robot import load_robot
    from armgen.runtime.compiled import load_compiled
    fns = build_functions(load_robot("two_link_paper")).functions
    m = load_compiled([fns["two_link_paper_mass"]], "ro_mass")["two_link_paper_mass"]
    print("mass", float(m([0.1, 0.2])[0, 0]))
    try:
        load_compiled([fns["two_link_paper_gravity"]], "ro_gravity")
    except ArmgenError as exc:
        print("refused:", exc)
""")


def test_a_read_only_cache_is_used_as_is_and_says_what_it_lacks_also_for_root(paper_functions, cache, tmp_path):
    import subprocess
    import sys
    compiled.load_compiled([mass_function(paper_functions)], "ro_mass", verbose=False)
    expected = float(paper_functions["mass"]([0.1, 0.2])[0, 0])
    paths = [cache, *cache.rglob("*")]
    for p in paths:
        p.chmod(0o555 if p.is_dir() else 0o444)
    try:
        r = subprocess.run([*unprivileged_prefix(), sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                           cwd=tmp_path, timeout=300)
    finally:
        for p in paths:
            p.chmod(0o755 if p.is_dir() else 0o644)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == f"mass {expected!r}"
    assert "(cached)" in r.stderr  # loaded as it is, nothing rebuilt
    assert lines[1].startswith(f"refused: the build cache {cache} is read-only and holds no usable build of "
                               "ro_gravity") and "--interpreted" in lines[1] and "ARMGEN_CACHE" in lines[1]
    assert sorted(p.name for p in cache.iterdir()) == [entry_of(cache, "ro_mass").name]


def test_a_read_only_cache_without_the_build_is_one_line_from_the_cli(tmp_path):
    from hostile import armgen
    ro = tmp_path / "ro-cache"
    ro.mkdir()
    ro.chmod(0o555)
    (tmp_path / "small.toml").write_text(SMALL_STUDY)
    try:
        r = armgen(["simulate", "--study", "small.toml", "--scheme", "uncompensated", "--out", "o", "--quiet"],
                   cwd=tmp_path, env={"ARMGEN_CACHE": str(ro)}, unprivileged=True)
    finally:
        ro.chmod(0o755)
    assert r.returncode == 1
    line = one_line(r.stderr)
    assert line.startswith("armgen: failed: the build cache") and "--interpreted" in line
    assert list(ro.iterdir()) == []


# ---------------------------------------------------------------------------------------------- whose cache it is
FOREIGN_UID = 65534  # nobody


def _place(cache, tag, where):
    entry = entry_of(cache, tag)
    return {"cache": cache, "entry": entry, "library": entry / f"lib{tag}.so", "record": entry / "build.json",
            "source": entry / f"{tag}.c"}[where]


@pytest.mark.parametrize("where", ["cache", "entry", "library", "record", "source"])
def test_a_cache_path_owned_by_another_user_is_refused_by_name(where, paper_functions, cache):
    import os
    tag = f"foreign_{where}"
    compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)
    path = _place(cache, tag, where)
    os.chown(path, FOREIGN_UID, -1)
    try:
        with pytest.raises(BuildError) as exc:
            compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)
    finally:
        os.chown(path, os.geteuid(), -1)
    message = str(exc.value)
    assert "\n" not in message and f" {path} is owned by uid {FOREIGN_UID}, neither you" in message
    assert f"rm -r {path}" in message and "ARMGEN_CACHE" in message
    compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)  # owned by me again: loaded


@pytest.mark.parametrize("where, mode, who", [("cache", 0o777, "group and others"), ("entry", 0o775, "its group"),
                                              ("library", 0o757, "others"), ("record", 0o666, "group and others")])
def test_a_cache_path_that_others_may_write_is_refused_with_the_fix(where, mode, who, paper_functions, cache):
    tag = f"writable_{where}"
    compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)
    path = _place(cache, tag, where)
    before = path.stat().st_mode & 0o777
    path.chmod(mode)
    try:
        with pytest.raises(BuildError) as exc:
            compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)
        assert str(exc.value).endswith(f" {path} is writable by {who} (mode {mode:04o}): not trusted, not loaded; "
                                       f"run chmod go-w {path}")
    finally:
        path.chmod(before)


def test_a_poisoned_library_of_another_user_with_a_matching_record_is_never_loaded(paper_functions, cache, tmp_path):
    """The attack: another user swaps in their own library and a record that matches it."""
    import os
    import shutil
    tag = "poison_mass"
    compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)
    compiled.load_compiled([paper_functions.functions[f"{ROBOT}_gravity"]], "other_gravity", verbose=False)
    entry = entry_of(cache, tag)
    lib = entry / f"lib{tag}.so"
    lib.unlink()
    shutil.copy(entry_of(cache, "other_gravity") / "libother_gravity.so", lib)
    record = json.loads((entry / "build.json").read_text())
    record["library_sha256"] = codegen.sha256_file(lib)
    (entry / "build.json").write_text(json.dumps(record))
    for p in (entry, lib, entry / "build.json"):
        os.chown(p, FOREIGN_UID, -1)
    with pytest.raises(BuildError, match=f"entry {entry} is owned by uid {FOREIGN_UID}"):
        compiled.load_compiled([mass_function(paper_functions)], tag, verbose=False)


def test_the_cache_creates_nothing_others_may_write_whatever_the_umask(paper_functions, tmp_path, monkeypatch):
    import os
    root = tmp_path / "new" / "cache"
    monkeypatch.setenv("ARMGEN_CACHE", str(root))
    old = os.umask(0o002)
    try:
        compiled.load_compiled([mass_function(paper_functions)], "umask_mass", verbose=False)
    finally:
        os.umask(old)
    entry = entry_of(root, "umask_mass")
    for p in (root.parent, root, entry, entry / "libumask_mass.so", entry / "build.json", entry / "umask_mass.c"):
        assert p.stat().st_mode & 0o022 == 0, (p, oct(p.stat().st_mode))
    compiled.load_compiled([mass_function(paper_functions)], "umask_mass", verbose=False)  # and trusts it


@pytest.mark.slow  # two compiled simulate runs, 5 s
def test_a_closed_loop_record_of_another_user_is_refused(tmp_path, cache, capsys):
    import os
    study = tmp_path / "small.toml"
    study.write_text(SMALL_STUDY)
    args = ["simulate", "--study", str(study), "--scheme", "uncompensated", "--out", str(tmp_path / "o"), "--quiet"]
    assert main(args) == 0
    (record,) = (cache / "loops").iterdir()
    os.chown(record, FOREIGN_UID, -1)
    capsys.readouterr()
    assert main(args) == 1
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"armgen: failed: the build cache's file {record} is owned by uid {FOREIGN_UID}"), line


@pytest.mark.parametrize("kind, words", [("file", "is a regular file, not a folder"),
                                         ("devnull", "is a character device, not a folder"),
                                         ("under-a-file", "cannot be created: {file} is a regular file, not a folder")])
def test_armgen_cache_naming_a_file_says_what_it_is_not_read_only(kind, words, tmp_path, monkeypatch, capsys):
    file = tmp_path / "a_file"
    file.write_text("the user's")
    value = {"file": str(file), "devnull": "/dev/null", "under-a-file": str(file / "cache")}[kind]
    monkeypatch.setenv("ARMGEN_CACHE", value)
    with pytest.raises(InputError) as exc:
        compiled.cache_dir()
    message = str(exc.value)
    assert message.startswith("field 'ARMGEN_CACHE': the build cache") and words.format(file=file) in message
    assert "read-only" not in message
    if kind != "devnull":
        return  # the CLI once: exit 2, one line
    (tmp_path / "small.toml").write_text(SMALL_STUDY)
    assert main(["simulate", "--study", str(tmp_path / "small.toml"), "--scheme", "uncompensated", "--out",
                 str(tmp_path / "o"), "--quiet"]) == 2
    assert words.format(file=file) in one_line(capsys.readouterr().err)
    assert file.read_text() == "the user's"

"""The markers in the files armgen writes into users' folders and its cache keep their values wherever the code that
writes them lives: a folder or cache entry written by an earlier armgen stays recognised (ARCHITECTURE.md)."""

import json
from pathlib import Path

import armgen
from armgen.derive.codegen import export, outfolder
from armgen.derive.codegen.manifest import MANIFEST_FORMAT
from armgen.runtime import loop_cache
from armgen.runtime.sweep import folder as sweep_folder

ROOT = Path(__file__).resolve().parents[1]


def test_the_markers_keep_their_values():
    assert MANIFEST_FORMAT == 1 and outfolder.JOURNAL_FORMAT == 1 and loop_cache.RECORD_FORMAT == 1
    assert export.EXPORT_GENERATOR == "armgen.derive.export"
    assert sweep_folder.GENERATOR == "armgen.runtime.sweep"


def test_a_generated_folder_and_an_export_say_so_in_their_manifests(tmp_path):
    shipped = json.loads((ROOT / "generated" / "paper" / "manifest.json").read_text())
    assert (shipped["format"], shipped["generator"]) == (1, "armgen.derive.codegen")
    study = armgen.load_study("paper").spec
    texts, _ = export.render_export(study, "ctc")
    manifest = json.loads(export.export_manifest({k: v.encode() for k, v in texts.items()}, study, "ctc", "double",
                                                 1e-3, None))
    assert (manifest["format"], manifest["generator"]) == (1, "armgen.derive.export")

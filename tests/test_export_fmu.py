"""armgen export --target fmu: the exported controller as an FMI 2.0 / 3.0 co-simulation FMU, checked by an FMI
tool armgen did not write (fmpy): its validation, a master on fmpy's FMU2Slave / FMU3Slave fed every sample of
armgen's sampled run of the exported C, fmpy's own build of ``sources/``; the FMU's semantics (step size,
Discard, reset, independent instances, θ(0)); a deterministic archive; ``armgen check``; bad options."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

import fmpy  # a test dependency (pyproject's test extra): an FMI tool armgen did not write
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from fmpy.fmi1 import FMICallException

import armgen
from armgen.derive.codegen.export import render_export
from armgen.derive.codegen.fmu import ZIP_MODE, ZIP_TIME, fmi_headers
from armgen.derive.codegen.outfolder import manifest_checksum, sha256_bytes
from armgen.derive.errors import InputError
from armgen.derive.study import load_study
from armgen.runtime.cli import main

from export_support import STRICT, run, tool

STUDY = "paper_1khz"
PREFIX = "paper_1khz_ffc"
H = 1e-3
FMU_HEADERS = Path(fmpy.__file__).parent / "c-code"   # fmpy's copy of the FMI standard headers


def export_fmu(out: Path, fmi: int, **kw):
    return armgen.export("ffc", out, study=STUDY, target="fmu", fmi=fmi, **kw)


class Master:
    """A co-simulation master on fmpy: per communication point set q, dq, q_d, dq_d, ddq_d, read tau, doStep."""

    def __init__(self, fmu: Path, unzipdir: Path | None = None, name: str = "instance", logs: list | None = None):
        self.unzipdir = str(unzipdir or extract(str(fmu)))
        self.md = read_model_description(self.unzipdir)
        self.fmi = int(self.md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.n = sum(1 for v in self.md.modelVariables if v.causality == "output")
        cls = FMU2Slave if self.fmi == 2 else FMU3Slave
        self.slave = cls(unzipDirectory=self.unzipdir, modelIdentifier=self.md.coSimulation.modelIdentifier,
                         instanceName=name, guid=self.md.guid)
        self.logs = logs if logs is not None else []
        if self.fmi == 3:   # FMI 2.0: fmpy's default logger prints the messages on stdout
            self.slave.instantiate(logMessage=self._log)
        else:
            self.slave.instantiate()
        self.t = 0.0
        self.inputs = [self.vr[f"{k}[{j + 1}]"] for k in ("q", "dq", "q_d", "dq_d", "ddq_d") for j in range(self.n)]
        self.outputs = [self.vr[f"tau[{j + 1}]"] for j in range(self.n)]

    def _log(self, env, status, category, message):
        self.logs.append(f"[{status}] {category.decode()}: {message.decode()}")

    def set(self, vrs, values):
        return (self.slave.setReal if self.fmi == 2 else self.slave.setFloat64)(vrs, list(values))

    def get(self, vrs):
        return np.array((self.slave.getReal if self.fmi == 2 else self.slave.getFloat64)(vrs))

    def initialize(self, theta0=None):
        if self.fmi == 2:
            self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode() if self.fmi == 2 else self.slave.enterInitializationMode(startTime=0.0)
        if theta0 is not None:
            self.set([self.vr[f"theta0[{i + 1}]"] for i in range(len(theta0))], theta0)
        self.slave.exitInitializationMode()
        self.t = 0.0

    def sample(self, row) -> np.ndarray:
        """One communication point: set the inputs, read tau_k, doStep(t_k, H)."""
        self.set(self.inputs, row)
        tau = self.get(self.outputs)
        self.slave.doStep(currentCommunicationPoint=self.t, communicationStepSize=H)
        self.t += H
        return tau

    def run(self, rows) -> np.ndarray:
        return np.array([self.sample(r) for r in rows])

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def sample_rows(samples, study) -> np.ndarray:
    """Per controller sample: what the controller read (q, dq; measured ones if the study has a sensor model) and
    the desired q_d, dq_d, ddq_d."""
    q = samples.q_meas if samples.q_meas is not None else samples.q
    dq = samples.dq_meas if samples.dq_meas is not None else samples.dq
    ddq_d = study.trajectory.values(samples.t)[2].T
    return np.hstack([q, dq, samples.q_d, samples.dq_d, ddq_d])


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The FMI 3.0 FMU of paper_1khz's ffc, its verification run over one period (armgen's sampled run of the
    exported C, kept; one period's window holds the start-up transient, so the torque bounds may fail it), and
    the FMI 2.0 one."""
    root = tmp_path_factory.mktemp("fmu")
    study = load_study(STUDY)
    outcome = export_fmu(root / "fmi3", 3, verify_horizon=study.period)
    assert outcome.verification.result.error is None and outcome.result is not None
    export_fmu(root / "fmi2", 2, verify=False)
    return {"root": root, "study": study, "run": outcome.verification.result.samples,
            3: root / "fmi3" / f"{PREFIX}.fmu", 2: root / "fmi2" / f"{PREFIX}.fmu"}


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_validates_the_fmu_and_it_holds_the_exported_c(fmus, fmi):
    assert validate_fmu(str(fmus[fmi])) == []
    md = read_model_description(str(fmus[fmi]))
    assert md.fmiVersion == f"{fmi}.0" and md.coSimulation.modelIdentifier == PREFIX
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    assert float(md.defaultExperiment.stepSize) == H
    if fmi == 3:
        assert float(md.coSimulation.fixedInternalStepSize) == H
    names = {v.name: v for v in md.modelVariables}
    M = load_study(STUDY).fuzzy.rules
    for k, unit in (("q", "rad"), ("dq", "rad/s"), ("q_d", "rad"), ("dq_d", "rad/s"), ("ddq_d", "rad/s2")):
        assert all(names[f"{k}[{j}]"].causality == "input" and names[f"{k}[{j}]"].unit == unit for j in (1, 2))
    assert [u.variable.name for u in md.outputs] == ["tau[1]", "tau[2]"]
    inputs = {names[f"{k}[{j}]"] for k in ("q", "dq", "q_d", "dq_d", "ddq_d") for j in (1, 2)}
    assert all(set(u.dependencies) == inputs for u in md.outputs)     # direct feedthrough, declared
    assert sum(v.name.startswith("theta0[") and v.causality == "parameter" for v in md.modelVariables) == M
    texts, _ = render_export(load_study(STUDY), "ffc", "double", H)
    with zipfile.ZipFile(fmus[fmi]) as zf:
        for name in (f"{PREFIX}.c", f"{PREFIX}.h"):   # the same verified C step, not a re-implementation
            assert zf.read(f"sources/{name}").decode() == texts[name]
        assert ("sources/buildDescription.xml" in zf.namelist()) == (fmi == 3)


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_an_fmpy_master_fed_armgens_sampled_run_gives_its_torques(fmus, fmi):
    """Every controller sample of armgen's sampled run of the exported C (the export's verification, one period
    of paper_1khz): the FMU's tau_k equal the run's to 1e-12."""
    samples = fmus["run"]
    rows = sample_rows(samples, fmus["study"])
    m = Master(fmus[fmi])
    m.initialize()
    tau = m.run(rows)
    m.close()
    assert rows.shape[0] == round(fmus["study"].period / H) + 1 == 6284   # every sample, t = 0 to one period
    err = np.abs(tau - samples.tau) / np.maximum(1.0, np.abs(samples.tau))
    assert err.max() <= 1e-12, err.max()
    assert np.abs(samples.tau).max() > 1.0   # a run that computes torques, not zeros


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_the_sources_build_with_fmpys_source_build_and_strict_gcc_to_the_same_torques(fmus, fmi, tmp_path):
    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(fmus[fmi]) as zf:
        zf.extractall(unzipped)
    srcs = sorted((unzipped / "sources").glob("*.c"))
    run([tool("gcc"), *STRICT, "-O2", "-fPIC", "-shared", f"-I{FMU_HEADERS}", f"-I{unzipped / 'sources'}", *srcs,
         "-o", tmp_path / "strict.so", "-lm"])
    shutil.rmtree(unzipped / "binaries")
    from fmpy.build import build_platform_binary
    build_platform_binary(unzipped)
    assert list((unzipped / "binaries").rglob(f"{PREFIX}.*"))
    rows = sample_rows(fmus["run"], fmus["study"])[:500]
    ours = Master(fmus[fmi])
    ours.initialize()
    built = Master(fmus[fmi], unzipdir=unzipped)
    built.initialize()
    a, b = ours.run(rows), built.run(rows)
    assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(a).max())
    assert np.abs(a - fmus["run"].tau[:500]).max() <= 1e-12 * max(1.0, np.abs(a).max())


def _rows(fmus, count=200):
    return sample_rows(fmus["run"], fmus["study"])[:count]


@pytest.mark.parametrize("fmi", [2, 3])
def test_reset_restarts_and_two_instances_are_independent(fmus, fmi):
    rows = _rows(fmus)
    a = Master(fmus[fmi], name="a")
    a.initialize()
    a.set(a.inputs, rows[0])
    np.testing.assert_array_equal(a.get(a.outputs), a.get(a.outputs))   # reading tau advances nothing
    first = a.run(rows)
    a.slave.reset()
    a.initialize()
    again = a.run(rows)
    np.testing.assert_array_equal(first, again)
    b = Master(fmus[fmi], unzipdir=Path(a.unzipdir), name="b")   # same library, one process
    a.slave.reset()
    a.initialize()
    b.initialize()
    other = rows[::-1].copy()                 # b sees other inputs: its adaptation must not leak into a
    got_a, got_b = [], []
    for ra, rb in zip(rows, other):
        got_a.append(a.sample(ra))
        got_b.append(b.sample(rb))
    np.testing.assert_array_equal(np.array(got_a), first)
    c = Master(fmus[fmi], unzipdir=Path(a.unzipdir), name="c")
    c.initialize()
    np.testing.assert_array_equal(np.array(got_b), c.run(other))
    fresh = Master(fmus[fmi], unzipdir=Path(a.unzipdir), name="fresh")
    fresh.initialize()
    assert np.abs(first[-1] - fresh.run(rows[-1:])[0]).max() > 1e-9   # Θ̂ adapted: the same inputs, another tau


@pytest.mark.parametrize("fmi", [2, 3])
def test_theta0_is_a_parameter_tunable_before_initialisation_only(fmus, fmi):
    rows = _rows(fmus, 3)
    M = fmus["study"].fuzzy.rules
    default = Master(fmus[fmi])
    default.initialize()
    tau0 = default.run(rows)
    tuned = Master(fmus[fmi], unzipdir=Path(default.unzipdir))
    tuned.initialize(theta0=[5.0] * M)
    tau5 = tuned.run(rows)
    assert np.abs(tau5 - tau0).max() > 1e-6
    with pytest.raises(FMICallException, match="status 3"):   # variability fixed: not tunable once initialised
        tuned.set([tuned.vr["theta0[1]"]], [1.0])


def step_status(m: Master, t: float, h: float) -> int:
    """The status of doStep(t, h) (fmpy raises for Discard and Error)."""
    try:
        m.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    except FMICallException as exc:
        return int(re.search(r"status (\d)", str(exc)).group(1))
    return 0


@pytest.mark.parametrize("fmi", [2, 3])
def test_another_step_size_is_an_error_and_a_step_error_is_discard_with_a_log(fmus, fmi, capfd):
    m = Master(fmus[fmi])
    m.initialize()
    row = _rows(fmus, 1)[0]
    m.set(m.inputs, row)
    assert step_status(m, 0.0, 2 * H) == 3               # Error: not the sample time
    assert step_status(m, 0.0, H) == 0
    m.set([m.vr["q[1]"]], [float("nan")])
    assert step_status(m, H, H) == 2                     # Discard: the C step refused a NaN input
    m.set([m.vr["q[1]"]], [row[0]])
    assert step_status(m, H, H) == 0                     # the state was left as it was: stepping goes on
    logs = "\n".join(m.logs) + capfd.readouterr().out
    assert re.search(r"step size 0.002\d* s: this FMU steps only at the controller's sample time 0.001", logs), logs
    assert re.search(r"the controller step at t = 0.001\d* s failed: an input is NaN or infinite \(state unchanged\)",
                     logs), logs
    m.close()


def _entries(fmu: Path) -> dict[str, tuple]:
    with zipfile.ZipFile(fmu) as zf:
        return {i.filename: (zf.read(i), i.date_time, i.external_attr, i.compress_type) for i in zf.infolist()}


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_archive_is_deterministic_sorted_with_fixed_times_and_modes(fmi, tmp_path):
    first, again = (export_fmu(tmp_path / d, fmi, verify=False).result.out / f"{PREFIX}.fmu" for d in "ab")
    with zipfile.ZipFile(first) as zf:
        names = zf.namelist()
    assert names == sorted(names) and any(n.startswith("binaries/") for n in names)
    a, b = _entries(first), _entries(again)
    assert sorted(a) == sorted(b)
    for name in a:
        assert a[name][1:] == (ZIP_TIME, (0o100000 | ZIP_MODE) << 16, zipfile.ZIP_DEFLATED), name
        if not name.startswith("binaries/"):
            assert a[name] == b[name], name   # byte-identical
    md = a["modelDescription.xml"][0].decode()
    assert "generationDateAndTime" not in md


def _rewrite(folder: Path, entries: dict[str, bytes] | bytes, *, list_entries: bool) -> None:
    """Replace the folder's FMU by one of ``entries``, its manifest updated (checksums too) as armgen would write
    it; ``list_entries``: the manifest's table of entries too (else it keeps the old one)."""
    from armgen.derive.codegen.fmu import fmu_archive
    fmu = folder / f"{PREFIX}.fmu"
    data = entries if isinstance(entries, bytes) else fmu_archive(entries)
    fmu.write_bytes(data)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"][fmu.name] = sha256_bytes(data)
    if list_entries:
        manifest["fmu"]["entries"] = {k: hashlib.sha256(v).hexdigest() for k, v in entries.items()}
    manifest["manifest_sha256"] = manifest_checksum(manifest)
    (folder / "manifest.json").write_text(json.dumps(manifest))


def test_armgen_check_verifies_the_fmu_entry_by_entry_and_its_model_description(fmus, tmp_path, capsys):
    folder = tmp_path / "f"
    shutil.copytree(fmus[3].parent, folder)
    assert main(["check", str(folder)]) == 0
    assert "2 files match manifest.json" in capsys.readouterr().out
    entries = {k: v[0] for k, v in _entries(folder / f"{PREFIX}.fmu").items()}
    good = dict(entries)
    entries["modelDescription.xml"] = entries["modelDescription.xml"].replace(b"</fmiModelDescription>", b"")
    _rewrite(folder, entries, list_entries=False)
    with pytest.raises(InputError, match="entry modelDescription.xml differs from the manifest's sha256"):
        armgen.check(folder)
    _rewrite(folder, entries, list_entries=True)
    with pytest.raises(InputError, match="modelDescription.xml does not parse"):
        armgen.check(folder)
    _rewrite(folder, good, list_entries=True)
    assert main(["check", str(folder)]) == 0
    _rewrite(folder, dict(good, **{"extra.txt": b"x"}), list_entries=False)
    assert main(["check", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not listed: extra.txt" in err, err
    manifest = json.loads((folder / "manifest.json").read_text())
    crafted = dict(manifest, fmu=dict(manifest["fmu"], file="../elsewhere.fmu"))
    crafted["manifest_sha256"] = manifest_checksum(crafted)
    (folder / "manifest.json").write_text(json.dumps(crafted))
    with pytest.raises(InputError, match="does not name a listed .fmu file"):   # never a path outside the folder
        armgen.check(folder)
    (folder / "manifest.json").write_text(json.dumps(manifest))
    _rewrite(folder, b"PK\x03\x04 not a zip", list_entries=False)
    with pytest.raises(InputError, match="is not a readable FMU archive"):
        armgen.check(folder)


def test_a_failed_verification_still_writes_the_fmu_saying_so_and_exits_1(tmp_path, capsys):
    """The paper's ffc design diverges when sampled at 1 kHz (tests/test_export_verify.py)."""
    out = tmp_path / "ffc"
    assert main(["export", "--controller", "ffc", "--out", str(out), "--target", "fmu", "--fmi", "2",
                 "--quiet"]) == 1
    assert "diverged at t = " in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "manifest.json", "paper_ffc.fmu"]
    md = read_model_description(str(out / "paper_ffc.fmu"))
    assert md.fmiVersion == "2.0" and re.search(r"verified: false \(.*diverged at t = ", md.description)
    readme = (out / "README.md").read_text()
    assert "verified: false" in readme and "Do not deploy" in readme
    assert json.loads((out / "manifest.json").read_text())["verification"]["status"] == "failed"
    assert main(["check", str(out)]) == 0


@pytest.mark.parametrize("args, words", [
    (["--target", "fmu", "--fmi", "4"], "field '--fmi': must be one of 2, 3"),
    (["--fmi", "3"], "field '--fmi': is an option of --target fmu only"),
    (["--target", "fmi"], "field '--target': must be one of c, fmu"),
])
def test_bad_fmu_options_are_one_line_exit_2_and_write_nothing(tmp_path, capsys, args, words):
    out = tmp_path / "x"
    assert main(["export", "--controller", "ffc", "--study", STUDY, "--out", str(out), *args, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
    assert not out.exists()
    with pytest.raises(InputError, match="fmi"):
        armgen.export("ffc", out, study=STUDY, target="fmu", fmi=True)


@pytest.mark.parametrize("controller, precision", [("ctc", "double"), ("ffc", "float")])
def test_a_law_without_rules_and_a_float_law_give_valid_strict_c_fmus(tmp_path, controller, precision):
    res = armgen.export(controller, tmp_path / "o", study=STUDY, target="fmu", precision=precision,
                        verify=False).result
    fmu = res.out / f"{res.prefix}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    thetas = [v for v in md.modelVariables if v.name.startswith("theta0[")]
    assert len(thetas) == (0 if controller == "ctc" else load_study(STUDY).fuzzy.rules)
    unzipped = tmp_path / "u"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    run([tool("gcc"), *STRICT, "-fPIC", "-shared", f"-I{FMU_HEADERS}", f"-I{unzipped / 'sources'}",
         *sorted((unzipped / "sources").glob("*.c")), "-o", tmp_path / "x.so", "-lm"])
    m = Master(fmu)
    m.initialize()
    rows = np.tile([0.1, -0.2, 0.0, 0.0, 0.5, -0.5, 0.0, 0.0, 0.0, 0.0], (3, 1))
    tau = m.run(rows)
    texts, _ = render_export(load_study(STUDY), controller, precision, H)
    assert np.all(np.isfinite(tau)) and np.abs(tau).max() > 1.0
    for version in (2, 3):   # armgen's copies of the standard headers are fmpy's (the Modelica Association's)
        assert fmi_headers(version) == {k: (FMU_HEADERS / k).read_text() for k in fmi_headers(version)}
    with zipfile.ZipFile(fmu) as zf:
        assert zf.read(f"sources/{res.prefix}.c").decode() == texts[f"{res.prefix}.c"]

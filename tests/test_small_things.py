"""What a notebook user trips over (issue #25, item 3): ``armgen --version``, a replaced study that says what
changed, ``dir(armgen)``, tables past four joints, the paper's columns only for the paper's study."""

import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

import armgen
from armgen.runtime.api.table1 import LINE_WIDTH, format_ep_periods, format_table1, is_paper_study
from armgen.runtime.cli import main


def test_version_prints_the_version_and_exits_0():
    r = subprocess.run([sys.executable, "-m", "armgen.runtime.cli", "--version"], capture_output=True, text=True)
    assert (r.returncode, r.stdout, r.stderr) == (0, f"armgen {armgen.__version__}\n", "")
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0


def test_a_replaced_study_says_what_changed_in_repr_describe_and_label():
    paper = armgen.load_study("paper")
    study = paper.replace({"design.L": 1e6}).replace({"gains": {"Kp": [90, 80]}, "plant.link2.mass": 2.5e-3})
    label = "paper + design.L = 1e6, gains.Kp = [90, 80], plant.link2.mass = 0.0025"
    assert study.label == label
    assert repr(study).startswith(f"<armgen.Study {label}: plant two_link_paper")
    assert study.describe().splitlines()[0].startswith(f"study {label} (")
    assert repr(paper).startswith("<armgen.Study paper: ") and paper.describe().startswith("study paper (")


def test_table1_json_settings_name_the_changes():
    study = armgen.load_study("paper").replace({"design.L": 1e6, "schemes": ["nominal", "uncompensated"]})
    table = armgen.table1(study, horizon=2 * np.pi, compiled=False)
    settings = json.loads(table.to_json())["settings"]
    assert settings["study"] == "paper + design.L = 1e6, schemes = ['nominal', 'uncompensated']"
    assert settings["replaced"] == {"design.L": 1e6, "schemes": ["nominal", "uncompensated"]}
    assert settings["L"] == 1e6
    assert repr(table).startswith("<armgen.Table1 paper + design.L = 1e6")
    plain = armgen.table1(armgen.load_study("paper").replace({"schemes": ["nominal"]}), horizon=2 * np.pi,
                          compiled=False)
    assert json.loads(plain.to_json())["settings"]["study"] == "paper + schemes = ['nominal']"


def test_dir_of_armgen_lists_only_public_names():
    names = dir(armgen)
    assert names == sorted(armgen.__all__)
    assert not {"TYPE_CHECKING", "annotations", "importlib"} & set(names)
    assert {"load_robot", "robots", "Study", "InputError", "__version__"} <= set(names)


def fake_results(n, schemes=("uncompensated", "fbc", "ffc"), periods=3, efforts=True):
    """SchemeResult stand-ins: metrics of distinct, recognisable values per scheme and joint."""
    out = {}
    for k, s in enumerate(schemes):
        v = lambda base: np.array([base * (k + 1) + j for j in range(n)], float)  # noqa: E731
        m = SimpleNamespace(Ep=v(1000) * 1e-9, Ev=v(2000) * 1e-9, peak_tau=v(10.0), rms_tau=v(3.0), tv_tau=v(70.0))
        out[s] = SimpleNamespace(metrics=m, trajectory=SimpleNamespace(q=np.zeros((4, n))), sample_time=None,
                                 samples=None, t_fail=None, ep_periods=np.full((periods, n), 1e-4 * (k + 1)))
    return out


@pytest.mark.parametrize("n", [5, 7, 12])
def test_tables_past_four_joints_keep_lines_short_and_every_value(n):
    results = fake_results(n, periods=40)
    text = format_table1(results, efforts=[87.0] * n) + "\n" + format_ep_periods(results, 2 * np.pi)
    widest = max(len(line) for line in text.splitlines())
    assert widest <= LINE_WIDTH, widest        # 7 joints: 99 characters (it was over 300); 12: two blocks
    lines = text.splitlines()
    head = lines.index(next(l for l in lines if l.startswith("E_p (rad^2)")))
    ep = lines[head + 2]                                                  # fbc's E_p row
    shown = min(n, 7)                                                     # joints side by side
    assert lines[head].split()[-2:] == ["joint", str(shown)]
    assert ep.split()[0] == "fbc" and [float(x) for x in ep.split()[1:]] == pytest.approx(
        results["fbc"].metrics.Ep[:shown].tolist(), rel=1e-4)
    if n > shown:                                                         # the rest below, same rows
        rest = lines[head + 4:head + 8]
        assert rest[0].split()[:2] == ["joint", str(shown + 1)] and rest[2].split()[0] == "fbc"
        assert [float(x) for x in rest[2].split()[1:]] == pytest.approx(results["fbc"].metrics.Ep[shown:].tolist(),
                                                                        rel=1e-4)
    peak = next(l for l in lines if l.startswith("ffc") and "%" not in l and "x" not in l and
                float(l.split()[1]) == results["ffc"].metrics.peak_tau[0])
    assert len(peak.split()) == shown + 1
    assert "paper" not in text
    per_joint = [l for l in lines if "joint 3: " in l]
    assert len(per_joint) == 3                           # E_p per period: a line per scheme for joint 3


def test_tables_up_to_four_joints_keep_a_row_per_scheme():
    text = format_table1(fake_results(4), efforts=[None] * 4)
    row = next(l for l in text.splitlines() if l.startswith("fbc "))
    assert len(row.split()) == 1 + 2 * 4                # E_p and E_v of every joint on the scheme's row


def test_paper_columns_only_for_the_paper_study(tmp_path):
    results = fake_results(2)
    assert "Table 1 (paper)" in format_table1(results, paper=True) and "| paper" in format_table1(results, paper=True)
    mine = format_table1(results)
    assert "paper" not in mine and "E_p reduction against uncompensated\n" in mine + "\n"
    assert is_paper_study(armgen.load_study("paper").spec) and is_paper_study(armgen.load_study("paper_1khz").spec)
    assert not is_paper_study(armgen.load_study("panda").spec)
    # a two-joint study of another arm (the paper's robots copied under other names) is not the paper's
    from armgen.derive.mechanics.locate import shipped_robot_path
    for name in ("two_link_paper", "two_link_paper_nominal"):
        text = shipped_robot_path(name).read_text().replace(f'name = "{name}"', f'name = "my_{name}"')
        (tmp_path / f"my_{name}.toml").write_text(text)
    study = armgen.load_study("paper").replace({"plant": str(tmp_path / "my_two_link_paper.toml"),
                                                "model": str(tmp_path / "my_two_link_paper_nominal.toml")})
    assert study.n == 2 and not is_paper_study(study.spec)
    table = armgen.table1(study.replace({"schemes": ["nominal", "uncompensated"]}), horizon=2 * np.pi,
                          compiled=False)
    assert table.paper == {} and "paper" not in table.format()
    assert "paper" not in table.simulations["nominal"].summary()

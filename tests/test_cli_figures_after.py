"""The command line prints its results before it waits for the figures (drawn by child processes meanwhile): a
table's text is on standard output while its figures are still being drawn, and every figure exists once the
command returns."""

from armgen.runtime import figure_process


def test_the_table_is_printed_before_the_command_waits_for_its_figures(tmp_path, monkeypatch, capsys):
    from armgen.runtime.cli import main
    waits = []
    real_close = figure_process.Painter.close

    def close(self):
        waits.append(capsys.readouterr().out)   # what the command had printed when it began to wait
        real_close(self)

    monkeypatch.setattr(figure_process.Painter, "close", close)
    out = tmp_path / "o"
    assert main(["table1", "--quiet", "--horizon", "6.3", "--out", str(out)]) == 0
    assert waits and waits[0].startswith("Table 1") and "wrote 5 CSV files and figures" in waits[0]
    assert sorted(p.name for p in out.glob("*.png")) == sorted(f"{s}.png" for s in
                                                              ("nominal", "uncompensated", "fuzzy", "fbc", "ffc",
                                                               "compare"))
    assert "and compare.png into" in waits[0]


def test_runs_that_ended_leave_their_figures_to_finish_and_an_interrupt_abandons_them(tmp_path, monkeypatch):
    import numpy as np
    from armgen.runtime.trajectory import Trajectory
    t = np.arange(200) * 0.01
    wave = np.sin(t)[:, None]
    tr = Trajectory("ffc", t, wave, wave, wave, wave, wave, wave, np.zeros(200))
    monkeypatch.setattr(figure_process, "USE", True)
    monkeypatch.setattr(figure_process, "DEFER", True)
    with figure_process.run_figures(tmp_path, 1, False, 1) as painter:
        painter.draw(tr, tmp_path / "a.png")
    assert len(figure_process._PENDING) == 1
    figure_process.finish()
    assert not figure_process._PENDING and (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"
    with figure_process.run_figures(tmp_path, 1, False, 1) as painter:
        painter.draw(tr, tmp_path / "b.png")
        child = painter._child
    figure_process.abandon_pending()
    assert child.wait(timeout=10) is not None and not figure_process._PENDING

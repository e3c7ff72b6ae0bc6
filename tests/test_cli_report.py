"""`jaxfatigue report`: output and option checks before any work, and one report with a
population end to end."""

import pytest

from jaxfatigue._report import _render
from jaxfatigue.cli import main


def test_an_existing_report_is_kept_without_force(tmp_path, capsys):
    out = tmp_path / "report.html"
    out.write_text("previous")
    assert main(["report", "--out", str(out)]) == 2
    assert "--out" in capsys.readouterr().err and out.read_text() == "previous"


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--out", "report.txt"], "--out must be an .html file"),
        (["--n", "0"], "--n must be >= 1, got 0"),
        (["--population", "missing.toml"], "--population: cannot read missing.toml"),
        (["--minutes", "-5"], "minutes must be > 0 min"),
        (["--model", "ma2010"], "model must be one of"),
    ],
)
def test_bad_options_exit_2_before_any_work(tmp_path, capsys, monkeypatch, args, match):
    monkeypatch.chdir(tmp_path)
    assert main(["report", *args]) == 2
    assert match in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing written


def test_a_population_file_needs_its_table(tmp_path, capsys):
    pop = tmp_path / "pop.toml"
    pop.write_text('sex = "female"\n')
    assert main(["report", "--population", str(pop), "--out", str(tmp_path / "r.html")]) == 2
    assert "needs a [population] table" in capsys.readouterr().err


def test_pdf_without_chromium_is_refused_first(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(_render, "find_chromium", lambda: None)
    out = tmp_path / "r.html"
    assert main(["report", "--pdf", "--out", str(out)]) == 2
    assert "--pdf needs Chromium" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_report_with_a_population(tmp_path, capsys):
    pop = tmp_path / "pop.toml"
    pop.write_text(
        '[population]\nsex = "female"\nstature = 1.62\nmass = 62.0\n'
        'k_shoulder = {dist = "lognormal", mean = 0.3, sd = 0.1}\n'
    )
    out = tmp_path / "r.html"
    args = ["report", "--population", str(pop), "--n", "300", "--grid", "5", "--out", str(out)]
    assert main([*args, "--minutes", "20"]) == 0
    html = out.read_text()
    assert html.count("<svg") == 5  # the population's curve too
    assert "of female operators reach a risk level within the 20-minute work" in html
    assert "k_shoulder" in html and "sampled parameter" in html
    assert main(args) == 2  # exists: kept
    assert out.read_text() == html

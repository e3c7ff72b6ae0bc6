"""Atomic output files and output checks (`jaxfatigue._io`)."""

import os
import signal

import pytest

import jaxfatigue as jf
from jaxfatigue import _io
from jaxfatigue._io import check_output_dir, check_output_file, write_text
from jaxfatigue.cli._main import interrupt_message


def _write_new_pair(csv, units):
    """Replace the CSV and its units file together, in one output transaction."""
    with _io.output_transaction():
        write_text(csv, "new\n")
        write_text(units, "new units\n")


def test_atomic_write_replaces_only_when_complete(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")

    def failing(tmp):
        tmp.write_text("half of the new")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        jf.io.atomic_write(target, failing)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]  # no temporary left

    jf.io.atomic_write(target, lambda tmp: tmp.write_text("new\n"))
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


def test_atomic_write_survives_keyboard_interrupt(tmp_path):
    target = tmp_path / "out.json"
    write_text(target, "{}")

    def interrupted(tmp):
        tmp.write_text("{")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        jf.io.atomic_write(target, interrupted)
    assert target.read_text() == "{}"
    assert len(list(tmp_path.iterdir())) == 1


def test_written_file_has_the_usual_permissions(tmp_path):
    target = write_text(tmp_path / "a.txt", "x")
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask


def test_output_checks(tmp_path):
    existing = tmp_path / "r.csv"
    existing.write_text("x")
    with pytest.raises(jf.io.OutputError, match=r"--out: .*r.csv exists; pass --force"):
        check_output_file(existing, option="--out")
    assert check_output_file(existing, option="--out", force=True) == existing
    with pytest.raises(jf.io.OutputError, match="does not exist"):
        check_output_file(tmp_path / "no" / "r.csv", option="--out")
    with pytest.raises(jf.io.OutputError, match="is a directory"):
        check_output_file(tmp_path, option="--out")
    with pytest.raises(jf.io.OutputError, match="is not a directory"):
        check_output_dir(existing, option="--plot")
    assert check_output_dir(tmp_path / "new" / "figs", option="--plot")


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into read-only directories")
def test_read_only_directory_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    with pytest.raises(jf.io.OutputError, match="not writable"):
        check_output_file(ro / "r.csv", option="--out")


@pytest.mark.parametrize("where", ["/proc", "/sys"])
def test_a_file_system_that_refuses_files_is_refused_before_any_work(where):
    # the permission bits say "writable" to root; only a real file creation tells
    with pytest.raises(jf.io.OutputError, match=f"--out: cannot create a file in {where}"):
        check_output_file(f"{where}/r.csv", option="--out")
    with pytest.raises(jf.io.OutputError, match=f"--plot: cannot create a file in {where}"):
        check_output_dir(where, option="--plot")


def _pair(tmp_path):
    csv, units = tmp_path / "r.csv", tmp_path / "r.csv.units.json"
    csv.write_text("old\n")
    units.write_text("old units\n")
    return csv, units


def test_a_transaction_replaces_its_files_together_or_not_at_all(tmp_path):
    csv, units = _pair(tmp_path)
    with pytest.raises(RuntimeError, match="late failure"):
        with _io.output_transaction():
            write_text(csv, "new\n")
            write_text(units, "new units\n")
            assert csv.read_text() == "old\n"  # staged, not yet replaced
            assert _io.staged_file(csv).read_text() == "new\n"
            raise RuntimeError("late failure")
    assert (csv.read_text(), units.read_text()) == ("old\n", "old units\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.csv.units.json"]
    before = len(_io.committed_outputs())
    _write_new_pair(csv, units)
    assert (csv.read_text(), units.read_text()) == ("new\n", "new units\n")
    assert _io.committed_outputs()[before:] == [csv, units]


def test_an_interrupt_swallowed_earlier_stops_the_commit(tmp_path):
    # A Ctrl-C whose KeyboardInterrupt was swallowed (e.g. in a gc callback) was noted:
    # nothing is committed after it.
    csv, units = _pair(tmp_path)
    _io.request_interrupt()
    try:
        with pytest.raises(KeyboardInterrupt):
            _write_new_pair(csv, units)
    finally:
        _io.clear_interrupt()
    assert (csv.read_text(), units.read_text()) == ("old\n", "old units\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.csv.units.json"]


def test_ctrl_c_during_the_renames_lands_after_them(tmp_path, monkeypatch):
    csv, units = _pair(tmp_path)
    real = os.replace

    def replace_then_ctrl_c(src, dst):
        real(src, dst)
        if str(dst).endswith(".csv"):
            signal.raise_signal(signal.SIGINT)  # between the CSV's rename and the units'

    monkeypatch.setattr(os, "replace", replace_then_ctrl_c)
    before = len(_io.committed_outputs())
    # Python's own Ctrl-C handler, whatever a test before this one in the worker left.
    outer = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            _write_new_pair(csv, units)
    finally:
        signal.signal(signal.SIGINT, outer)
    # both were replaced (never a new CSV beside the old units), and the record says so
    assert (csv.read_text(), units.read_text()) == ("new\n", "new units\n")
    assert _io.committed_outputs()[before:] == [csv, units]
    assert "written, complete: " + str(csv) in interrupt_message([csv, units])
    assert interrupt_message([]) == "interrupted (no output file was changed)"


def test_a_swallowed_ctrl_c_still_ends_the_run_with_130(monkeypatch, capsys):
    # The KeyboardInterrupt was lost (raised inside a gc callback), the command finished:
    # the run still reports the interrupt and exits 130, not 0.
    from jaxfatigue.cli import _main

    def finishes_after_a_lost_interrupt(argv):
        _io.request_interrupt()
        return 0

    monkeypatch.setattr(_main, "main", finishes_after_a_lost_interrupt)
    try:
        assert _main.console_main(["models"]) == 130
    finally:
        _io.clear_interrupt()
        signal.signal(signal.SIGINT, signal.default_int_handler)
    assert "interrupted (no output file was changed)" in capsys.readouterr().err

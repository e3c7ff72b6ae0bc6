"""Atomic output files and output checks (`jaxfatigue._io`)."""

import os

import pytest

import jaxfatigue as jf
from jaxfatigue._io import check_output_dir, check_output_file, write_text


def test_atomic_write_replaces_only_when_complete(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")

    def failing(tmp):
        tmp.write_text("half of the new")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        jf.atomic_write(target, failing)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]  # no temporary left

    jf.atomic_write(target, lambda tmp: tmp.write_text("new\n"))
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


def test_atomic_write_survives_keyboard_interrupt(tmp_path):
    target = tmp_path / "out.json"
    write_text(target, "{}")

    def interrupted(tmp):
        tmp.write_text("{")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        jf.atomic_write(target, interrupted)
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
    with pytest.raises(jf.OutputError, match=r"--out: .*r.csv exists; pass --force"):
        check_output_file(existing, option="--out")
    assert check_output_file(existing, option="--out", force=True) == existing
    with pytest.raises(jf.OutputError, match="does not exist"):
        check_output_file(tmp_path / "no" / "r.csv", option="--out")
    with pytest.raises(jf.OutputError, match="is a directory"):
        check_output_file(tmp_path, option="--out")
    with pytest.raises(jf.OutputError, match="is not a directory"):
        check_output_dir(existing, option="--plot")
    assert check_output_dir(tmp_path / "new" / "figs", option="--plot")


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into read-only directories")
def test_read_only_directory_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    with pytest.raises(jf.OutputError, match="not writable"):
        check_output_file(ro / "r.csv", option="--out")

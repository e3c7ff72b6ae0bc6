"""Output files that are never half-written: write to a temporary file, then rename.

Every file the library or its CLI writes (CSV, NetCDF, PNG, JSON, text) goes through
[`atomic_write`][]: the data go to a temporary file in the target's own directory (so the
final rename stays on one file system and is atomic), which replaces the target only once it
is complete and flushed to disk. An interrupted or failed write (Ctrl-C, a full disk, an
exception in the writer) removes the temporary file and leaves any previous file intact.
"""

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


class OutputError(ValueError):
    """An output setting that cannot work (missing or read-only directory, a directory where
    a file is expected, an existing file without `--force`): raised before any computation."""


def atomic_write(path: str | os.PathLike, writer: Callable[[Path], None]) -> Path:
    """Call `writer(tmp)` to write a temporary file next to `path`, then rename it to `path`.

    **Arguments:**

    - `path`: the file to create or replace.
    - `writer`: writes the complete output to the path it is given (which keeps `path`'s
      suffix, so that e.g. matplotlib infers the format).

    **Returns:** `path` as a `Path`.

    **Raises:** whatever `writer` raises (the temporary file is removed and `path` is left as
    it was), and `OSError` if the directory cannot be written.
    """
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(
        dir=path.parent if str(path.parent) else ".",
        prefix=f".{path.name}.",
        suffix=f".tmp{path.suffix}",
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        writer(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        mode = 0o666 & ~_umask()
        os.chmod(tmp, mode)  # mkstemp creates 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    """[`atomic_write`][] of a UTF-8 text file."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_output_file(path: str | os.PathLike, *, option: str, force: bool = False) -> Path:
    """Check, before any work, that `path` can be written: its directory exists and is
    writable, it is not a directory, and it does not exist yet unless `force`.

    **Raises:** [`OutputError`][] naming `option` and the path.
    """
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise OutputError(f"{option}: {path} is a directory; give a file name")
    if not parent.is_dir():
        raise OutputError(f"{option}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option}: the directory {parent} is not writable")
    if path.exists() and not force:
        raise OutputError(f"{option}: {path} exists; pass --force to replace it")
    return path


def check_output_dir(path: str | os.PathLike, *, option: str) -> Path:
    """Check, before any work, that the directory `path` exists and is writable or can be
    created (its nearest existing ancestor is a writable directory).

    **Raises:** [`OutputError`][] naming `option` and the path.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option}: {path} exists and is not a directory")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"{option}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"{option}: {probe} is not writable")
    return path


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """[`atomic_write`][] of a matplotlib figure (format from `path`'s suffix), then close
    it."""
    path = Path(path)
    fmt = path.suffix.lstrip(".") or "png"
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt))
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


#: Appended to a CSV's name for its units file: `results.csv` → `results.csv.units.json`.
UNITS_SUFFIX = ".units.json"


def units_path(csv_path: str | os.PathLike) -> Path:
    """The units file of a CSV: `results.csv` → `results.csv.units.json`."""
    path = Path(csv_path)
    return path.with_name(path.name + UNITS_SUFFIX)


def write_csv_units(csv_path: str | os.PathLike, columns: list[str], units: dict) -> Path:
    """Write the units of a CSV's columns next to it ([`units_path`][]), atomically:
    `{"jaxfatigue_units": 1, "csv": name, "columns": {column: unit}}` in the CSV's column
    order, `""` for a dimensionless or text column.

    **Raises:** `KeyError` naming a column that has no unit in `units` (a bug: every column
    a library CSV writes has one).
    """
    import json

    missing = [c for c in columns if c not in units]
    if missing:
        raise KeyError(f"no unit for the CSV column(s) {', '.join(missing)}")
    meta = {
        "jaxfatigue_units": 1,
        "csv": Path(csv_path).name,
        "columns": {c: units[c] for c in columns},
    }
    return write_text(units_path(csv_path), json.dumps(meta, indent=1, ensure_ascii=False) + "\n")

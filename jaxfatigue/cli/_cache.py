"""`jaxfatigue cache [--clear]`: where compiled programs are kept, and clearing them."""

import shutil

from jaxfatigue_launcher import CACHE_ENV, NO_CACHE_ENV, cache_dir


def add_cache_parser(sub) -> None:
    c = sub.add_parser(
        "cache",
        help="show (or --clear) the persistent compilation cache",
        description=(
            "Compiled programs are kept so that a second run of a command starts quickly. "
            f"Directory: ${CACHE_ENV}, else $XDG_CACHE_HOME/jaxfatigue/jax, else "
            f"~/.cache/jaxfatigue/jax. Switch it off with --no-cache or {NO_CACHE_ENV}=1."
        ),
    )
    c.add_argument("--clear", action="store_true", help="delete the cached programs")


def run_cache(args) -> int:
    path = cache_dir()
    files = [p for p in path.rglob("*") if p.is_file()] if path.is_dir() else []
    size = sum(p.stat().st_size for p in files)
    if args.clear:
        if path.is_dir():
            shutil.rmtree(path)
        print(f"cleared {path} ({len(files)} files, {size / 1e6:.1f} MB)")
    else:
        print(f"{path}: {len(files)} files, {size / 1e6:.1f} MB")
    return 0

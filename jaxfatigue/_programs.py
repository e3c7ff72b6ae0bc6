"""Traced programs kept between processes (`jax.export`), for applications that start often.

Off unless an application (the CLI) calls [`set_program_dir`][]: importing the library never
turns it on. With a directory set, [`call`][] runs `fn(*args)` through a serialized
`jax.export.Exported` kept there, so that a second process with the same options and shapes
skips tracing (and, with JAX's compilation cache, compiling).
"""

import hashlib
from collections.abc import Callable
from pathlib import Path

import equinox as eqx
import jax

_DIR: Path | None = None
_LOADED: dict[str, object] = {}  # key -> Exported, within one process
_SOURCE: str | None = None


def set_program_dir(path: Path | None) -> None:
    """Keep programs in `path` (`None`: off)."""
    global _DIR
    _DIR = None if path is None else Path(path)


def _source_hash() -> str:
    """A hash of the library's own source, so that a program traced from other code is never
    reused."""
    global _SOURCE
    if _SOURCE is None:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode())
            h.update(path.read_bytes())
        _SOURCE = h.hexdigest()[:16]
    return _SOURCE


def call(name: str, fn: Callable, args: tuple, out_structure, static: str = ""):
    """`fn(*args)`, through a kept program when a directory is set.

    **Arguments:**

    - `name`: the program's name (part of its file name).
    - `fn`: the function; `args` its positional arguments (a pytree: arrays are the program's
      inputs, everything else is static and part of the key through its `repr`).
    - `out_structure`: the `PyTreeDef` of `fn`'s output (a kept program returns flat arrays).
    - `static`: more options to key on.

    **Returns:** `fn(*args)`.
    """
    if _DIR is None:
        return fn(*args)
    from jax import export

    from ._io import atomic_write

    dynamic, rest = eqx.partition(args, eqx.is_array)
    leaves, tree = jax.tree_util.tree_flatten(dynamic)
    spec = [(tuple(x.shape), str(x.dtype)) for x in leaves]
    text = "|".join(
        [
            name,
            static,
            repr(rest),
            str(tree),
            str(out_structure),
            repr(spec),
            jax.__version__,
            _source_hash(),
            str(jax.config.jax_enable_x64),
        ]
    )
    key = hashlib.sha256(text.encode()).hexdigest()[:24]
    path = _DIR / f"{name}-{key}.jaxexport"
    exported = _LOADED.get(key)
    if exported is None and path.is_file():
        try:
            exported = export.deserialize(bytearray(path.read_bytes()))
        except Exception:  # a damaged or incompatible file: trace again
            path.unlink(missing_ok=True)
            exported = None
    if exported is None:

        def flat(*xs):
            out = fn(*eqx.combine(jax.tree_util.tree_unflatten(tree, xs), rest))
            out_leaves, got = jax.tree_util.tree_flatten(out)
            if got != out_structure:
                raise TypeError(f"{name}: output structure {got} != {out_structure}")
            return tuple(out_leaves)

        exported = export.export(jax.jit(flat))(*leaves)
        try:
            _DIR.mkdir(parents=True, exist_ok=True)
            data = exported.serialize()
            atomic_write(path, lambda tmp: tmp.write_bytes(data))
        except OSError:
            pass  # no kept program rather than no result
    _LOADED[key] = exported
    return jax.tree_util.tree_unflatten(out_structure, exported.call(*leaves))

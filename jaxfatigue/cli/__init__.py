"""The `jaxfatigue` command line: a thin layer over the public API (`python -m jaxfatigue`)."""

from ._main import console_main as console_main
from ._main import main as main

"""Figures (matplotlib, imported only when a figure is drawn): one module per capability;
the public names are in `jaxfatigue.plotting`."""

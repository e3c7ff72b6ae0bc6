"""The ergonomist's report: one self-contained HTML file from a task (`jaxfatigue report`)."""

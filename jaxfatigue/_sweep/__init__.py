"""Sweeps: the cases, the compiled engine that evaluates them in chunks, the result."""

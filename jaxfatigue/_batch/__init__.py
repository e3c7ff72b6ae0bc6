"""Batches of cases: the case table (grid or list), the compiled vmapped engine that
evaluates them in chunks on every device, and why a case is invalid."""

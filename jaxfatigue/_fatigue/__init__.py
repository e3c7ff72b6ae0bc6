"""Fatigue models: the abstract base, Ma's models, the three-compartment model, the named
registry."""

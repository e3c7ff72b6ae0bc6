"""Hierarchical (Bayesian, NumPyro) identification of fatigue rates across subjects."""

"""The exact piecewise-linear engine of the three-compartment models (regime by regime,
switch times located by root finding)."""

"""Solve engines: the ODE engine (simulate, capacity, endurance) and the exact periodic and
piecewise paths with their quadrature."""

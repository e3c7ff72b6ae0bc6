"""What the exact engines share: a phase's samples (pieces cut at the torque zeros,
Gauss–Lobatto nodes, loads and Γ_MVC there), their derivative as the layout moves, the
quadrature tables and vectorised helpers."""

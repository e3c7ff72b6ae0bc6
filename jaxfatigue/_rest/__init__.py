"""Rest design: the least rest that keeps a shift safe (Ma's recovery model on the fast
path, the three-compartment models on their piecewise engine) and what both searches share."""

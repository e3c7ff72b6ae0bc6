"""The diffrax ODE engine: `simulate`, `capacity_at`, `endurance_time` and their compiled
cores (every model, any task; the reference the exact paths are tested against)."""

"""The exact periodic path for Ma's models: a whole shift from one cycle's integrals
(`periodic_summary`; MaRecovery's recovery cycles). It dispatches a three-compartment model
to the piecewise engine."""

"""Basin certificates: the format and the independent checker (imports nothing of the prover)."""

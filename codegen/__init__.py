"""flexred code generation: casadi functions for configuration-dependent M(θ), K(θ)."""

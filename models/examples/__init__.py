"""Example arms defined outside the report: :mod:`flexred.models.examples.fe_arm` (finite-element links)."""

__all__: list[str] = []

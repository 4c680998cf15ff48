"""The reduction methods (reductors) and their registry.

``methods`` (the registry: :func:`~flexred.reduction.reductors.methods.get_method`, the properties of
each method), ``balanced`` (square-root balanced truncation on arrays),
``shifted`` (the report's shifted balanced truncation), ``structure`` / ``structure_damped`` /
``structure_modal`` (structure- and rigid-body-preserving reductions), ``ncf`` (normalized coprime
factor balanced truncation), ``large`` / ``large_modes`` (sparse models: certified lowest modes),
``lqg_bt`` (LQG balanced truncation).
"""

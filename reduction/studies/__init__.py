"""Studies built on the library core: the report's examples and the comparison of methods.

``compare`` runs every registered method on the report's models, the finite-element arm and the
benchmarks (``flexred compare``, docs/compare.md). Each ``exampleN`` module reproduces an example of
the report (``flexred reproduce exampleN``) and exposes

``reproduce(outdir: pathlib.Path) -> dict``
    compute everything, write the figures into ``outdir`` and return a JSON-serialisable dict;
``format_text(result: dict) -> str``
    the human-readable report printed by ``flexred reproduce exampleN``.
"""

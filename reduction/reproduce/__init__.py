"""Reproduction of the report's examples; each ``exampleN`` module exposes

``reproduce(outdir: pathlib.Path) -> dict``
    compute everything, write the figures into ``outdir`` and return a JSON-serialisable dict;
``format_text(result: dict) -> str``
    the human-readable report printed by ``flexred reproduce exampleN``.
"""

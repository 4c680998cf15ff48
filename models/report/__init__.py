"""Numbers printed in CMU-RI-TR-92-08, with their provenance.

One module per example (:mod:`flexred.models.report.example1`, :mod:`flexred.models.report.example2`). Each value
records where it is printed (table, equation, page of the report) and how many significant digits
the print carries, so that tests compare at exactly that precision. Corrections of printed values
are never made here: they are documented in ``docs/errata.md`` and applied by the code that uses
the values.
"""

"""The exception hierarchy, re-exported from :mod:`flexred.errors` (where every class is defined).

Kept so that ``from flexred.models.errors import FlexredValueError`` keeps working until the
package layout moves in one go; new code imports from :mod:`flexred.errors`.

Examples
--------
>>> from flexred.models.errors import FlexredValueError
>>> import flexred.errors
>>> FlexredValueError is flexred.errors.FlexredValueError
True
"""

from __future__ import annotations

from flexred.errors import *  # noqa: F401,F403  (the one definition of every class)
from flexred.errors import __all__  # noqa: F401

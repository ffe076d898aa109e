"""What the standard library of a newer Python has, on every supported one (3.10 and up).

``tomllib`` (the TOML reader) joined the standard library in Python 3.11; on 3.10 the
same parser comes from its backport ``tomli`` (a core dependency there, nowhere else).
"""

from __future__ import annotations

import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib

__all__ = ["tomllib"]

"""Numbers as the study pages show them: a configured value exactly as staff typed it.

A pace of 0.75 s is "0.75" everywhere (tables, survey headers, charts, exports): never
rounded to "0.8" by a display format, never "0.7500".
"""

from __future__ import annotations


def seconds_text(value) -> str:
    """``value`` (seconds) in the shortest text that reads back as the same float:
    ``0.75`` -> ``"0.75"``, ``1.0`` -> ``"1"``, ``0.3333`` -> ``"0.3333"``."""
    if value is None or value == "":
        return ""
    number = float(value)
    if number.is_integer():
        return str(int(number))
    return repr(number)

"""Cells of the CSV files staff download: text a spreadsheet will not run as a formula.

A participant controls some exported text (the browser name their page reports, survey
answers); a cell starting with ``=``, ``+``, ``-``, ``@``, a tab or a carriage return is a
formula to Excel, LibreOffice and Google Sheets (CSV injection, OWASP). Such text is
exported with a leading apostrophe, which spreadsheets show as text; numbers stay numbers.
"""

from __future__ import annotations

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_safe(value):
    """``value`` unchanged unless it is text a spreadsheet would evaluate; then ``'`` + it."""
    if isinstance(value, str) and value.startswith(FORMULA_STARTS):
        return "'" + value
    return value

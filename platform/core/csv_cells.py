"""Cells of the CSV files staff download: text a spreadsheet will not run as a formula.

A participant controls some exported text (the browser name their page reports, survey
answers); a cell starting with ``=``, ``+``, ``-``, ``@``, a tab or a carriage return is a
formula to Excel, LibreOffice and Google Sheets (CSV injection, OWASP). Spreadsheets also
look past what comes before such a character when they read a cell: leading spaces, a line
feed, a byte-order mark or another invisible character, and they read the full-width forms
(``＝ ＋ － ＠``, which NFKC maps to the ASCII ones) and other dashes as the same operators.
So any text whose first character is one of these, or is white space, a control or an
invisible format character, or which NFKC-normalises to text starting with one, is exported
with a leading apostrophe, which spreadsheets show as text; numbers stay numbers.
"""

from __future__ import annotations

import unicodedata

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r", "\n")
"""What a spreadsheet may read as the start of a formula (OWASP's list, and a line feed)."""
_INVISIBLE_CATEGORIES = ("Cc", "Cf", "Zs", "Zl", "Zp")
"""Controls, format characters (the BOM, zero-width spaces), spaces and separators."""
_DASHES = "Pd"
"""Unicode dash punctuation (the minus sign's look-alikes: ``‐ – — ﹣``)."""


def formula_risk(text: str) -> bool:
    """Whether a spreadsheet could read ``text`` as a formula (see the module docstring)."""
    if not text:
        return False
    first = text[0]
    if first in FORMULA_STARTS or first.isspace():
        return True
    category = unicodedata.category(first)
    if category in _INVISIBLE_CATEGORIES or category == _DASHES or first == "\u2212":
        return True
    return unicodedata.normalize("NFKC", first).startswith(FORMULA_STARTS)


def spreadsheet_safe(value):
    """``value`` unchanged unless it is text a spreadsheet would evaluate; then ``'`` + it."""
    if isinstance(value, str) and formula_risk(value):
        return "'" + value
    return value

"""How a study's texts (consent, instructions) are shown: paragraphs, never line breaks.

Researchers write texts in the admin with their editor's line wrapping; a single newline
is part of a paragraph (a space), a blank line ends one, as in Markdown.
"""

from django import template
from django.utils.html import format_html_join

register = template.Library()


@register.filter
def seconds(value) -> str:
    """A configured number of seconds exactly (``0.75``, never ``0.8``): see
    :func:`studies.numbers.seconds_text`."""
    from studies.numbers import seconds_text

    try:
        return seconds_text(value)
    except (TypeError, ValueError):
        return ""


@register.filter
def paragraphs(text: str):
    """``text`` as ``<p>`` elements, escaped: blank lines part paragraphs, single newlines
    are spaces."""
    blocks = [" ".join(block.split()) for block in str(text or "").split("\n\n")]
    return format_html_join("\n", "<p>{}</p>", ((block,) for block in blocks if block))

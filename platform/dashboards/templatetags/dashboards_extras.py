"""Template filters of the dashboards."""

from django import template

register = template.Library()


@register.filter
def pvalue(value) -> str:
    """A p-value as people read it: ``p = 0.0230``, ``p < 0.0001``; a dash when there is none."""
    if value is None:
        return "—"
    try:
        value = float(value)
    except (TypeError, ValueError):
        return "—"
    if value != value:  # NaN
        return "—"
    return "p < 0.0001" if value < 0.0001 else f"p = {value:.4f}"

"""The paper's published figures are written in one module, ``eeg/published.py`` (decoding,
subjectivity, the RL claims), and the authors' published runs in ``rl/published.py``. A
second copy in another Python module, exact or rounded as a report prints it, fails here: a
(mean, std) pair, a series of runs or per-subject values, or a figure with three or more
decimals."""

from __future__ import annotations

import ast

from tests.architecture.sources import ROOT, python_sources

HOMES = {"eeg/published.py", "rl/published.py"}


def _numbers(value) -> tuple | None:
    if (
        isinstance(value, tuple | list)
        and value
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        return tuple(float(v) for v in value)
    return None


def _walk(value):
    yield value
    if isinstance(value, dict):
        for item in value.values():
            yield from _walk(item)
    elif isinstance(value, tuple | list):
        for item in value:
            yield from _walk(item)


def published_figures() -> tuple[set[tuple], set[float]]:
    """Every sequence of numbers (pairs and longer) and every figure with 3+ decimals that
    the two homes publish."""
    import eeg.published
    import rl.published

    sequences, precise = set(), set()
    for module in (eeg.published, rl.published):
        for name in dir(module):
            if not name.isupper():
                continue
            for value in _walk(getattr(module, name)):
                numbers = _numbers(value)
                if numbers is not None and len(numbers) >= 2:
                    sequences.add(numbers)
                    sequences.add(tuple(round(v, 2) for v in numbers))
                if isinstance(value, float) and len(repr(value).split(".")[-1]) >= 3:
                    precise.add(value)
    return sequences, precise


def copies_in(source: str, sequences: set[tuple], precise: set[float]) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Tuple | ast.List):
            values = [e.value if isinstance(e, ast.Constant) else None for e in node.elts]
            numbers = _numbers(values)
            if numbers is not None and len(numbers) >= 2 and numbers in sequences:
                found.append(f"line {node.lineno}: {numbers}")
        elif (
            isinstance(node, ast.Constant)
            and isinstance(node.value, float)
            and node.value in precise
        ):
            found.append(f"line {node.lineno}: {node.value}")
    return found


def test_no_second_copy_of_a_published_figure_in_python():
    sequences, precise = published_figures()
    assert len(sequences) > 10 and precise  # the homes were read
    copies = {}
    for path in python_sources():
        relative = path.relative_to(ROOT)
        if relative.as_posix() in HOMES:
            continue
        found = copies_in(path.read_text(), sequences, precise)
        if found:
            copies[relative.as_posix()] = found
    assert copies == {}


def test_the_checker_sees_a_rounded_copy():
    sequences, precise = published_figures()
    assert copies_in('PAPER = {"cv": (0.81, 0.02)}', sequences, precise)
    assert copies_in("x = 0.7556", sequences, precise)
    assert not copies_in("x = (0.5, 0.25)", sequences, precise)


def test_the_papers_figures_are_typed_in_one_module():
    """``rl.published`` states no paper figure of its own: what it has of the paper it
    imports from ``eeg.published``."""
    tree = ast.parse((ROOT / "rl" / "published.py").read_text(encoding="utf-8"))
    assigned = {
        target.id
        for node in ast.walk(tree)
        if isinstance(node, ast.Assign | ast.AnnAssign)
        for target in (node.targets if isinstance(node, ast.Assign) else [node.target])
        if isinstance(target, ast.Name)
    }
    assert {name for name in assigned if name.startswith("PAPER_")} <= {"PAPER_DECODING"}
    import eeg.published
    import rl.published

    assert rl.published.PAPER_RL is eeg.published.PAPER_RL
    assert rl.published.PAPER_DECODING["cv_auc"] is eeg.published.PAPER_CV_AUC

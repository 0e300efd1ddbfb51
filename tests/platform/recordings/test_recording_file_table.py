"""One table of recording files (eeg.io.suffixes): served as JSON to the upload page, which
groups dropped files exactly as ``errp upload`` does, and written nowhere else."""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from eeg.io import suffixes

pytestmark = pytest.mark.django_db

ROOT = Path(__file__).resolve().parents[3]
JS = ROOT / "frontend" / "static" / "js"

# the rules the table holds: partner endings, side-car endings, the CSV sniff
RULE_LITERALS = {
    *(p.suffix for f in suffixes.FILE_FORMATS for p in f.partners),
    *suffixes.MARKER_SIDECARS,
    *suffixes.BIDS_SIDECARS,
}
SNIFF = [p.decode() for p in suffixes.CSV_DIALECTS.values() if p]

# modules that implement one format (they write and name their own files) may name its parts
FORMAT_MODULES = {"eeg/io/brainvision.py", "eeg/io/eeglab.py", "eeg/io/openvibe_csv.py"}


def test_the_json_is_the_table(admin_client, client):
    response = admin_client.get("/recordings/file-formats.json")
    assert response.status_code == 200
    served = response.json()
    assert served == json.loads(json.dumps(suffixes.as_json()))
    by_name = {f["name"]: f for f in served["formats"]}
    for fmt in suffixes.FILE_FORMATS:
        entry = by_name[fmt.name]
        assert entry["suffixes"] == list(fmt.suffixes)
        assert [p["suffix"] for p in entry["partners"]] == [p.suffix for p in fmt.partners]
        assert entry["sidecars"] == list(fmt.sidecars)
    assert set(served["upload_suffixes"]) == set(suffixes.upload_suffixes())
    assert set(served["upload_suffixes"]) >= {s for s in suffixes.READ_SUFFIXES if s != ".vhdr"}
    assert ".vhdr" not in served["upload_suffixes"]  # alone it lacks its data: zipped
    assert client.get("/recordings/file-formats.json").status_code == 302  # staff only


def test_every_consumer_takes_its_endings_from_the_table(monkeypatch):
    """A format added to the table is read, accepted by the upload service and grouped."""
    from recordings.services import upload_suffixes

    toy = suffixes.FileFormat("toy", "Toy", (".toy",), (suffixes.Partner(".toyd", "D"),))
    monkeypatch.setattr(suffixes, "FILE_FORMATS", (*suffixes.FILE_FORMATS, toy))
    monkeypatch.setitem(suffixes.READ_SUFFIXES, ".toy", "toy")
    assert ".toy" not in upload_suffixes()  # it has a required partner: a zip
    assert suffixes.files_of(["a.toy", "a.toyd", "b.toyd"]) == {"a.toy": ["a.toyd"], "b.toyd": []}
    assert any(f["name"] == "toy" for f in suffixes.as_json()["formats"])


def _sniffs(tree) -> list[int]:
    """Lines that tell a CSV's dialect by its first bytes: a bytes literal of a dialect's
    prefix, or ``.startswith`` of its text."""
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, bytes):
            if node.value.decode("latin-1") in SNIFF:
                lines.append(node.lineno)
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "startswith"
            and any(isinstance(a, ast.Constant) and a.value in SNIFF for a in node.args)
        ):
            lines.append(node.lineno)
    return lines


def _string_constants(tree):
    """``(line, text)`` of every string literal of a module that is not a docstring."""
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and id(node) not in docstrings:
            value = node.value.decode("latin-1") if isinstance(node.value, bytes) else node.value
            if isinstance(value, str):
                yield node.lineno, value


SKIPPED = {".venv", ".git", "tests", "var", "node_modules", "__pycache__", "migrations"}


def _sources(root: Path, suffix: str):
    """The tree's own files ending in ``suffix`` (not the environment, tests, run-time state)."""
    for here, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d not in SKIPPED and not d.startswith("."))
        yield from (Path(here) / f for f in sorted(files) if f.endswith(suffix))


def _rule_copies(root: Path) -> list[str]:
    found = []
    for path in _sources(root, ".py"):
        rel = path.relative_to(root).as_posix()
        if rel == "eeg/io/suffixes.py" or rel in FORMAT_MODULES:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for line, text in _string_constants(tree):
            low = text.lower()
            # an ending as a rule (".vmrk", ".openvibe.markers.json"), not a file's name
            if low.startswith((".", "_")) and any(low.endswith(rule) for rule in RULE_LITERALS):
                found.append(f"{rel}:{line}: {text!r}")
        found += [f"{rel}:{line}: a CSV dialect sniff" for line in _sniffs(tree)]
    for path in _sources(root, ".js"):
        code = re.sub(r"//[^\n]*|/\*.*?\*/", "", path.read_text(encoding="utf-8"), flags=re.S)
        for rule in [*RULE_LITERALS, *SNIFF]:
            # the ending in a string or a regular expression, not a property (bids.eeg_suffix)
            pattern = r"(?<![\w)\]])" + re.escape(rule).replace(r"\.", r"\\?\.") + r"(?!\w)"
            for match in re.finditer(pattern, code, flags=re.I):
                line = code.count("\n", 0, match.start()) + 1
                found.append(f"{path.relative_to(root).as_posix()}:{line}: {rule!r}")
    return found


def test_no_second_copy_of_the_rules():
    copies = _rule_copies(ROOT)
    assert not copies, "\n".join(copies)


@pytest.mark.parametrize(
    ("where", "text"),
    [
        ("rig/x.py", 'SIDE = (".markers.json", ".markers.tsv")\n'),
        ("platform/x.py", 'def f(p):\n    return p.with_suffix(".vmrk")\n'),
        ("eeg/x.py", 'def f(h):\n    return h.startswith(b"Time:")\n'),
        ("frontend/static/js/x.js", "const SIDECAR = /\\.markers\\.json$/i;\n"),
        ("frontend/static/js/y.js", 'const PARTS = [".fdt"];\n'),
    ],
)
def test_the_copy_detector_finds_a_copy(tmp_path, where, text):
    target = tmp_path / where
    target.parent.mkdir(parents=True)
    target.write_text(text)
    assert len(_rule_copies(tmp_path)) >= 1


DROPS = [
    ["sub-07_catch.vhdr", "sub-07_catch.vmrk", "sub-07_catch.eeg", "S01_maze_raw.fif"],
    ["a.csv", "a.markers.json", "b.csv", "c.markers.tsv"],
    ["a.set", "a.fdt", "single.set", "lone.fdt"],
    ["sub-01_task-x_eeg.edf", "sub-01_task-x_events.tsv", "sub-01_task-x_channels.tsv"],
    ["x.vhdr", "x.eeg", "z_raw.fif.gz", "q.xdf", "q.markers.json", "notes.txt"],
]


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
@pytest.mark.parametrize("names", DROPS)
def test_the_page_groups_a_drop_as_errp_upload_does(names):
    """recording-files.js, given the served table, makes the same recordings as
    :func:`eeg.io.suffixes.files_of` (a file's marker side-car goes as the markers field)."""
    script = (
        f"import {{ groupFiles }} from {json.dumps((JS / 'recording-files.js').as_uri())};\n"
        f"const table = {json.dumps(suffixes.as_json())};\n"
        f"const files = {json.dumps(names)}.map((name) => ({{ name }}));\n"
        "const groups = groupFiles(files, table).map((g) => ({ name: g.name, kind: g.kind,"
        " problem: g.problem, files: g.files.map((f) => f.name),"
        " sidecar: g.sidecar ? g.sidecar.name : null }));\n"
        "console.log(JSON.stringify(groups));\n"
    )
    out = subprocess.run(
        ["node", "--input-type=module", "-e", script], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    groups = json.loads(out.stdout)
    page = {g["name"]: sorted(g["files"][1:] + ([g["sidecar"]] if g["sidecar"] else []))
            for g in groups}  # fmt: skip
    assert page == {main: sorted(rest) for main, rest in suffixes.files_of(names).items()}
    for g in groups:
        fmt = suffixes.file_format(g["name"])
        required = [p.suffix for p in fmt.partners if p.required] if fmt else []
        whole = all(any(f.lower().endswith(s) for f in g["files"]) for s in required)
        assert bool(g["problem"]) == (g["kind"] == "sidecar" or not whole), g
        assert g["kind"] == ("zip" if len(g["files"]) > 1 else g["kind"])

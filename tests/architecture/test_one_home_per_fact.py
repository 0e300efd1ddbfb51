"""One home per fact (issue 24): each fact below is written in one module, and every other
module reads it from there. Each test scans ErrP Lab's own Python (not the tests) with
``ast`` for a second copy that can be recognised, and a checker test shows it sees one.

- the observation protocol's timings: ``games.observed_agent`` (``P_ERR``,
  ``ACTION_INTERVAL_S``, ``TRANSITION_S``, ``INITIAL_PAUSE_S``); no parameter or option named
  like them has a number of its own as default;
- mean / SD helpers: ``eeg.stats``; a helper named like one elsewhere only calls it;
- the error-minus-correct average: ``eeg.stats.error_minus_correct``;
- game facts: ``games.sap.GAMES`` (the names), ``games.registration.GAME_SPECS`` (ids,
  limits, which state components are the agent); no literal lists every game, no literal
  Gymnasium id outside the registration;
- marker numbering: ``eeg.markers`` (``FIRST_MARKER_CODE``, ``MAX_MARKER_CODE``); the rig's
  codebook numbers texts as ``MarkerTable.from_texts`` does;
- the OpenViBE CSV header: ``eeg.io.openvibe_csv.header_fields``; OpenViBE's TCP tagging
  port: ``rig.openvibe_tcp.DEFAULT_PORT``.

``KNOWN_COPIES`` lists the copies still left in modules this change could not touch (each to
be moved to its home by their owner): the list may only shrink.
"""

from __future__ import annotations

import ast
from functools import cache, lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOPS = ("games", "eeg", "rl", "rig", "errp", "platform", "scripts", "benchmarks")
SKIP_PARTS = {"migrations", "__pycache__", ".venv", "node_modules"}

PROTOCOL_HOME = "games/observed_agent.py"
PROTOCOL_NAMES = ("P_ERR", "ACTION_INTERVAL_S", "TRANSITION_S", "INITIAL_PAUSE_S")
PROTOCOL_PARAMETERS = {
    "p_err",
    "interval",
    "pause",
    "transition",
    "action_interval",
    "action_interval_s",
    "initial_pause",
    "initial_pause_s",
}
"""Parameters (and ``--options``) that carry a protocol timing or the error rate."""
STATS_HOME = "eeg/stats.py"
STATS_HELPER_NAMES = {
    "_avg",
    "_mean",
    "_sd",
    "_sd0",
    "_std",
    "_stats",
    "_mean_std",
    "_mean_sd",
    "mean_std",
    "mean_sd",
    "mean_of",
    "std_of",
    "mean_and_std",
}
MEAN_HELPER_NAMES = {"_avg", "_mean", "mean_of"}
SD_CALLS = {"std", "nanstd", "stdev", "pstdev"}
MEAN_CALLS = {"mean", "nanmean", "average", "fmean"}
GAMES_HOME = "games/sap.py"
GAME_IDS_HOME = "games/registration.py"
MARKERS_HOME = "eeg/markers.py"
OPENVIBE_HOME = "eeg/io/openvibe_csv.py"
OPENVIBE_EVENT_COLUMNS = {"Event Id", "Event Date", "Event Duration"}

OPENVIBE_TCP_HOME = "rig/openvibe_tcp.py"
PREPROCESSING_HOME = "eeg/preprocessing.py"

KNOWN_COPIES: dict[str, set[str]] = {
    "openvibe_port": set(),
    "games": set(),
    "error_minus_correct": set(),
}


def _sources() -> list[Path]:
    out = []
    for top in TOPS:
        for path in sorted((ROOT / top).rglob("*.py")):
            if not SKIP_PARTS.intersection(path.relative_to(ROOT).parts):
                out.append(path)
    return out


@lru_cache(maxsize=1)
def _trees() -> dict[str, ast.Module]:
    return {
        str(path.relative_to(ROOT)): ast.parse(path.read_text(encoding="utf-8"), str(path))
        for path in _sources()
    }


def _protocol_values() -> set[float]:
    from games import observed_agent

    return {float(getattr(observed_agent, name)) for name in PROTOCOL_NAMES}


def _protocol_number(node: ast.AST | None) -> bool:
    """A literal number equal to one of the protocol's (another number is another choice,
    e.g. a benchmark's faster pace)."""
    return (
        isinstance(node, ast.Constant)
        and isinstance(node.value, int | float)
        and not isinstance(node.value, bool)
        and float(node.value) in _protocol_values()
    )


# --------------------------------------------------------------------------- the checkers
def protocol_copies(tree: ast.Module) -> list[str]:
    """Re-definitions of the protocol constants, and the protocol's numbers typed again as
    the default of a protocol parameter or ``--option``."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                if isinstance(target, ast.Name) and target.id in PROTOCOL_NAMES:
                    found.append(f"line {node.lineno}: {target.id} defined again")
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            args = node.args
            positional = [*args.posonlyargs, *args.args]
            pairs = list(
                zip(positional[len(positional) - len(args.defaults) :], args.defaults, strict=True)
            )
            pairs += [
                (a, d)
                for a, d in zip(args.kwonlyargs, args.kw_defaults, strict=True)
                if d is not None
            ]
            for arg, default in pairs:
                if arg.arg in PROTOCOL_PARAMETERS and _protocol_number(default):
                    found.append(f"line {node.lineno}: {arg.arg}={ast.unparse(default)}")
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "add_argument"
        ):
            flags = [
                a.value.lstrip("-").replace("-", "_")
                for a in node.args
                if isinstance(a, ast.Constant) and isinstance(a.value, str)
            ]
            default = next((k.value for k in node.keywords if k.arg == "default"), None)
            if PROTOCOL_PARAMETERS.intersection(flags) and _protocol_number(default):
                found.append(f"line {node.lineno}: --{flags[0]} default={ast.unparse(default)}")
    return found


def _called(node: ast.AST) -> set[str]:
    """The names of the functions and methods ``node`` calls (``np.std`` -> ``std``)."""
    out = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Call):
            if isinstance(n.func, ast.Name):
                out.add(n.func.id)
            elif isinstance(n.func, ast.Attribute):
                out.add(n.func.attr)
    return out


def stats_copies(tree: ast.Module) -> list[str]:
    """Mean / SD helpers defined here that compute an SD (or, named as a mean, a mean)
    themselves instead of calling :mod:`eeg.stats` (a helper of percentiles and means of
    latencies is another statistic)."""
    from_stats = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == "eeg.stats":
            from_stats.update(alias.asname or alias.name for alias in node.names)
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.FunctionDef) or node.name not in STATS_HELPER_NAMES:
            continue
        calls = _called(node)
        computes = calls & SD_CALLS or (node.name in MEAN_HELPER_NAMES and calls & MEAN_CALLS)
        if computes and not calls & from_stats:
            found.append(f"line {node.lineno}: {node.name}() computes it itself")
    return found


def _mean_call(node: ast.AST) -> bool:
    """``<epochs>[<selection>].mean(...)``."""
    return (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr == "mean"
        and isinstance(node.func.value, ast.Subscript)
    )


def error_minus_correct_copies(tree: ast.Module) -> list[str]:
    """``X[a].mean(...) - X[b].mean(...)``, or ``X[a].mean(...) - name`` where ``name`` was
    assigned ``X[b].mean(...)``: a difference of two class means written out."""
    means: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            if _mean_call(node.value):
                means.update(t.id for t in node.targets if isinstance(t, ast.Name))
            elif isinstance(node.value, ast.Tuple) and isinstance(node.targets[0], ast.Tuple):
                for target, value in zip(node.targets[0].elts, node.value.elts, strict=False):
                    if isinstance(target, ast.Name) and _mean_call(value):
                        means.add(target.id)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Sub):
            sides = [node.left, node.right]
            if all(_mean_call(s) or (isinstance(s, ast.Name) and s.id in means) for s in sides):
                found.append(f"line {node.lineno}: {ast.unparse(node)}")
    return found


def game_list_copies(tree: ast.Module, games: tuple[str, ...]) -> list[str]:
    """Literal lists / tuples / sets naming every game (a table keyed by game, such as the
    published figures or the simulator's per-game effects, is data about each game)."""
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.List | ast.Tuple | ast.Set):
            continue
        names = {i.value for i in node.elts if isinstance(i, ast.Constant)}
        if set(games) <= names:
            found.append(f"line {node.lineno}: {ast.unparse(node)[:80]}")
    return found


def game_id_copies(tree: ast.Module, env_ids: set[str]) -> list[str]:
    return [
        f"line {node.lineno}: {node.value!r}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and node.value in env_ids
    ]


def marker_range_copies(tree: ast.Module) -> list[str]:
    """``2**53`` (the marker codes' bound) written again."""
    return [
        f"line {node.lineno}: {ast.unparse(node)}"
        for node in ast.walk(tree)
        if isinstance(node, ast.BinOp)
        and isinstance(node.op, ast.Pow)
        and isinstance(node.left, ast.Constant)
        and node.left.value == 2
        and isinstance(node.right, ast.Constant)
        and node.right.value == 53
    ]


def openvibe_header_copies(tree: ast.Module) -> list[str]:
    """The OpenViBE CSV's event columns or its ``Time:<rate>Hz`` first column written again."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            text = node.value
            if any(column in text for column in OPENVIBE_EVENT_COLUMNS):
                found.append(f"line {node.lineno}: {text[:60]!r}")
        elif isinstance(node, ast.JoinedStr):
            head = node.values[0] if node.values else None
            if isinstance(head, ast.Constant) and str(head.value).startswith("Time:"):
                found.append(f"line {node.lineno}: {ast.unparse(node)[:60]}")
    return found


def _name_of(func: ast.AST) -> str | None:
    """``f`` of ``f(...)`` or ``m.f(...)``."""
    if isinstance(func, ast.Name):
        return func.id
    return func.attr if isinstance(func, ast.Attribute) else None


def epoch_pooling_copies(tree: ast.Module) -> list[str]:
    """``EpochSet(np.concatenate(...), ...)``: epoch sets pooled by hand (the rule of which
    sets pool and what the pooled set keeps is :func:`eeg.preprocessing.pool_epoch_sets`)."""
    found = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Call)
            and _name_of(node.func) == "EpochSet"
            and any(
                isinstance(arg, ast.Call) and _name_of(arg.func) in {"concatenate", "vstack"}
                for arg in [*node.args, *(k.value for k in node.keywords)]
            )
        ):
            found.append(f"line {node.lineno}: {ast.unparse(node)[:80]}")
    return found


def _stripped_of_docstrings(tree: ast.Module) -> ast.Module:
    """``tree`` without its bare string statements (docstrings, attribute docstrings): prose
    may name a fact's value."""
    for node in ast.walk(tree):
        for field, value in ast.iter_fields(node):
            if isinstance(value, list) and any(_bare_string(v) for v in value):
                setattr(node, field, [v for v in value if not _bare_string(v)])
    return tree


def _bare_string(node) -> bool:
    return (
        isinstance(node, ast.Expr)
        and isinstance(node.value, ast.Constant)
        and isinstance(node.value.value, str)
    )


@cache
def _stripped(name: str) -> ast.Module:
    return _stripped_of_docstrings(_trees()[name])


def _scan(check, *, home: str, fact: str | None = None, **kwargs) -> dict[str, list[str]]:
    """``{module: copies}`` of every module but ``home`` and the fact's known copies."""
    allowed = KNOWN_COPIES.get(fact, set()) if fact else set()
    found = {}
    for name in _trees():
        if name == home or name in allowed:
            continue
        hits = check(_stripped(name), **kwargs)
        if hits:
            found[name] = hits
    return found


def openvibe_port_copies(tree: ast.Module) -> list[str]:
    """OpenViBE's TCP tagging port written again (as a number or inside an address)."""
    from rig.openvibe_tcp import DEFAULT_PORT

    return [
        f"line {node.lineno}: {node.value!r}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and not isinstance(node.value, bool)
        and (
            node.value == DEFAULT_PORT
            or (isinstance(node.value, str) and f":{DEFAULT_PORT}" in node.value)
        )
    ]


# --------------------------------------------------------------------------- the facts
def test_the_protocol_timings_have_one_home():
    assert _scan(protocol_copies, home=PROTOCOL_HOME) == {}


def test_mean_and_sd_helpers_have_one_home():
    assert _scan(stats_copies, home=STATS_HOME) == {}


def test_the_error_minus_correct_average_has_one_home():
    assert _scan(error_minus_correct_copies, home=STATS_HOME, fact="error_minus_correct") == {}


def test_the_list_of_games_has_one_home():
    from games.sap import GAMES

    found = _scan(game_list_copies, home=GAMES_HOME, fact="games", games=GAMES)
    assert found == {}


def test_the_gymnasium_ids_have_one_home():
    from games.registration import AUTHORS_MAZE_ID, ENV_IDS

    env_ids = {*ENV_IDS.values(), AUTHORS_MAZE_ID}
    assert _scan(game_id_copies, home=GAME_IDS_HOME, env_ids=env_ids) == {}


def test_the_marker_code_range_has_one_home():
    assert _scan(marker_range_copies, home=MARKERS_HOME) == {}


def test_the_rig_numbers_marker_texts_as_eeg_does():
    from eeg.markers import FIRST_MARKER_CODE, MarkerTable
    from rig.markers_out import MarkerCodebook

    texts = ["b", "a", "b", "c", "a", "d"]
    codebook = MarkerCodebook()
    codes = [codebook.code_for(t) for t in texts]
    assert codebook.table().codes == MarkerTable.from_texts(texts).codes
    assert codes[0] == FIRST_MARKER_CODE


def test_the_openvibe_header_has_one_home():
    assert _scan(openvibe_header_copies, home=OPENVIBE_HOME) == {}


def test_the_rig_writes_the_header_the_reader_reads(tmp_path):
    from eeg.io.openvibe_csv import header_fields
    from rig.recorder import SessionRecorder

    recorder = SessionRecorder(tmp_path / "s.fif", ["Fz", "Cz"], 250.0)
    recorder.open()
    try:
        first = recorder.csv_path.read_text(encoding="utf-8").splitlines()[0]
    finally:
        recorder.abort()
    assert first.split(",") == header_fields(250.0, ["Fz", "Cz"])
    assert first == "Time:250Hz,Epoch,Fz,Cz,Event Id,Event Date,Event Duration"


def test_the_openvibe_tagging_port_has_one_home():
    assert _scan(openvibe_port_copies, home=OPENVIBE_TCP_HOME, fact="openvibe_port") == {}


def test_pooling_epoch_sets_has_one_home():
    assert _scan(epoch_pooling_copies, home=PREPROCESSING_HOME) == {}


def test_the_known_copies_are_still_there():
    """A copy moved to its home leaves ``KNOWN_COPIES``: the list only shrinks."""
    from games.sap import GAMES

    checks = {"games": lambda tree: game_list_copies(tree, GAMES)}
    checks["error_minus_correct"] = error_minus_correct_copies
    checks["openvibe_port"] = openvibe_port_copies
    for fact, names in KNOWN_COPIES.items():
        for name in names:
            assert checks[fact](_stripped(name)), f"{name} no longer copies {fact}: drop it"


# --------------------------------------------------------------------------- the checkers work
def _parse(source: str) -> ast.Module:
    return ast.parse(source)


@pytest.mark.parametrize(
    "source",
    [
        "P_ERR = 0.2",
        "def f(*, interval: float = 1.5): pass",
        "def f(pause=10.0): pass",
        "p.add_argument('--p-err', type=float, default=0.2)",
    ],
)
def test_the_protocol_checker_sees_a_copy(source):
    assert protocol_copies(_parse(source))


def test_the_protocol_checker_accepts_a_reader():
    source = (
        "from games.observed_agent import P_ERR\n"
        "def f(p_err=P_ERR, n_actions=300): pass\n"
        "p.add_argument('--p-err', default=P_ERR)\n"
    )
    assert protocol_copies(_parse(source)) == []


def test_the_stats_checker_sees_a_copy_and_accepts_a_reader():
    assert stats_copies(_parse("import numpy as np\ndef _sd(v): return float(np.std(v))"))
    reader = "from eeg.stats import mean_std\ndef _stats(v): return mean_std(v, ddof=0)"
    assert stats_copies(_parse(reader)) == []


def test_the_error_minus_correct_checker_sees_a_copy():
    assert error_minus_correct_copies(_parse("d = X[y == 1].mean(0) - X[y == 0].mean(0)"))
    two_steps = "e, c = X[y == 1].mean(axis=0), X[y == 0].mean(axis=0)\nd = e - c"
    assert error_minus_correct_copies(_parse(two_steps))
    assert error_minus_correct_copies(_parse("d = error_minus_correct(X, e, c) - 1")) == []


def test_the_game_checkers_see_a_copy():
    games = ("wobble", "catch", "maze")
    assert game_list_copies(_parse("CHOICES = ('maze', 'catch', 'wobble', 'auto')"), games)
    assert game_list_copies(
        _parse("p.add_argument('--game', choices=['wobble', 'catch', 'maze'])"), games
    )
    assert game_list_copies(_parse("X = ('maze', 'catch')"), games) == []
    assert game_id_copies(_parse("gym.make('errp/Maze-v0')"), {"errp/Maze-v0"})


def test_the_marker_and_header_checkers_see_a_copy():
    assert marker_range_copies(_parse("ok = code < 2**53"))
    assert openvibe_header_copies(_parse("TAIL = 'Event Id,Event Date,Event Duration'"))
    assert openvibe_header_copies(_parse("h = f'Time:{rate}Hz'"))
    assert openvibe_port_copies(_parse("def f(port=15361): pass"))
    assert openvibe_port_copies(_parse("ADDRESS = 'localhost:15361'"))


def test_the_pooling_checker_sees_a_copy():
    copy = _parse(
        "import numpy as np\n"
        "from eeg.preprocessing import EpochSet\n"
        "def pool(a, b):\n"
        "    return EpochSet(np.concatenate([a.X, b.X]), np.concatenate([a.y, b.y]), [], a.times,"
        " a.ch_names, a.sfreq)\n"
    )
    assert epoch_pooling_copies(copy)
    reader = _parse("from eeg.preprocessing import EpochSet\nEpochSet(X, y, [], t, names, 256.0)\n")
    assert epoch_pooling_copies(reader) == []


def test_a_docstring_may_name_a_value():
    source = 'def f():\n    """One action every 1.5 s; Event Id in the header."""\n    return 1\n'
    assert openvibe_header_copies(_parse(source))
    assert openvibe_header_copies(_stripped_of_docstrings(_parse(source))) == []

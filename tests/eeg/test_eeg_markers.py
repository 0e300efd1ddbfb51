"""The SAP marker grammar, code tables, packed codes and TCP tagging frames."""

from __future__ import annotations

import json

import pytest

from eeg.markers import (
    MarkerError,
    MarkerTable,
    format_marker,
    is_sap_marker,
    pack_sap_code,
    parse_marker,
    parse_tcp_tag_frame,
    tcp_tag_frame,
    unpack_sap_code,
)
from games.observed_agent import observation_session
from games.sap import SAP

MAZE = SAP("maze", 0, 3, (1, 1), 1, (1, 2), "correct", onset=14.5)


def test_format_example():
    assert format_marker(MAZE) == "sap/v1 game=maze ep=0 step=3 s=1:1 a=1 s2=1:2 o=correct"


@pytest.mark.parametrize("game", ["wobble", "catch", "maze"])
def test_round_trip_every_game(game):
    saps = observation_session(game, n_actions=60, seed=3)
    for sap in saps:
        text = format_marker(sap)
        assert "," not in text and ";" not in text and "\t" not in text
        assert text.isascii() and text.isprintable() and len(text) < 80
        back = parse_marker(text, onset=sap.onset)
        assert back == sap and back.onset == sap.onset


def test_negative_and_empty_states():
    sap = SAP("wobble", 2, 0, (-1, 3), 0, (), "omission")
    assert parse_marker(format_marker(sap)) == sap


def test_brainvision_type_prefix_and_whitespace():
    text = format_marker(MAZE)
    assert parse_marker("Comment/" + text) == MAZE
    assert parse_marker("  " + text + "\n") == MAZE
    assert is_sap_marker("Stimulus/" + text)
    assert not is_sap_marker("BAD_blink") and not is_sap_marker("New Segment/")


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("hello", "no 'sap/' prefix"),
        ("sap/v2 game=maze ep=0 step=0 s=1:1 a=1 s2=1:2 o=correct", "unsupported marker version"),
        ("sap/v1 game=maze ep=0 step=0 s=1:1 a=1 s2=1:2", "missing field(s) o"),
        ("sap/v1 game=maze ep=0 step=0 s=1:1 a=1 s2=1:2 o=correct x=1", "unknown field 'x'"),
        ("sap/v1 game=maze ep=0 ep=1 step=0 s=1:1 a=1 s2=1:2 o=correct", "duplicate field 'ep'"),
        ("sap/v1 game=maze ep=zero step=0 s=1:1 a=1 s2=1:2 o=correct", "is not an integer"),
        ("sap/v1 game=maze ep=0 step=0 s=1,1 a=1 s2=1:2 o=correct", "is not a ':'-joined state"),
        ("sap/v1 game=pong ep=0 step=0 s=1:1 a=1 s2=1:2 o=correct", "unknown game 'pong'"),
        ("sap/v1 game=maze ep=0 step=0 s=1:1 a=1 s2=1:2 o=bad", "unknown outcome 'bad'"),
        ("sap/v1 game=maze  ep=0 step=0 s=1:1 a=1 s2=1:2 o=correct", "empty field"),
        ("sap/v1 game=maze ep step=0 s=1:1 a=1 s2=1:2 o=correct", "is not key=value"),
    ],
)
def test_parse_errors_are_clear(text, problem):
    with pytest.raises(MarkerError) as exc:
        parse_marker(text)
    assert problem in str(exc.value)
    assert repr(text.strip()) in str(exc.value) or "prefix" in problem


def test_marker_table_round_trip(tmp_path):
    saps = observation_session("catch", n_actions=30, seed=1)
    table = MarkerTable.from_saps(saps)
    assert sorted(table.codes) == list(range(1, 31))
    for ext in (".json", ".tsv"):
        path = table.write(tmp_path / f"t{ext}")
        back = MarkerTable.read(path)
        assert back.codes == table.codes
    assert table.text_for(1) == format_marker(saps[0])
    assert table.code_for(format_marker(saps[5])) == 6
    assert json.loads(table.to_json())["format"] == "errp-marker-table/v1"


def test_marker_table_errors(tmp_path):
    with pytest.raises(MarkerError, match="two codes"):
        MarkerTable({1: "a", 2: "a"})
    with pytest.raises(MarkerError, match="1..2"):
        MarkerTable({0: "a"})
    table = MarkerTable({1: "a"})
    with pytest.raises(MarkerError, match="code 7 is not in the marker table"):
        table.text_for(7)
    with pytest.raises(MarkerError, match="not in the marker table"):
        table.code_for("b")
    bad = tmp_path / "bad.tsv"
    bad.write_text("code\tmarker\nx\ty\n")
    with pytest.raises(MarkerError, match=r"bad.tsv: line 2"):
        MarkerTable.read(bad)
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "other"}')
    with pytest.raises(MarkerError, match="bad.json"):
        MarkerTable.read(bad)
    with pytest.raises(MarkerError, match="cannot read"):
        MarkerTable.read(tmp_path / "missing.json")


@pytest.mark.parametrize("game", ["wobble", "catch", "maze"])
def test_packed_codes_round_trip(game):
    for i, sap in enumerate(observation_session(game, n_actions=40, seed=2)):
        code = pack_sap_code(sap)
        assert 0 < code < 2**64
        back = unpack_sap_code(code, episode=sap.episode, step=sap.step)
        assert back == sap
        del i


def test_packed_code_limits():
    with pytest.raises(MarkerError, match="6 bits"):
        pack_sap_code(SAP("wobble", 0, 0, (64, 1), 0, (1, 1), "correct"))
    with pytest.raises(MarkerError, match="too long"):
        pack_sap_code(SAP("catch", 0, 0, (1, 2, 3, 4, 5), 0, (1, 2, 3, 4), "correct"))
    with pytest.raises(MarkerError, match="bit 63"):
        unpack_sap_code(5)


def test_tcp_tag_frames():
    frame = tcp_tag_frame(33025)
    assert len(frame) == 24 and frame[:8] == b"\0" * 8
    assert frame[8:16] == (33025).to_bytes(8, "little")
    assert parse_tcp_tag_frame(frame) == (33025, 0)
    code = pack_sap_code(MAZE)
    assert parse_tcp_tag_frame(tcp_tag_frame(code, 12345)) == (code, 12345)
    with pytest.raises(MarkerError, match="24 bytes"):
        parse_tcp_tag_frame(b"abc")

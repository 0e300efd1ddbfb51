"""The platform's JSON APIs share one edge (:mod:`core.api_edge`): one error body, one
reading of the ``Authorization`` header, one 429 / 503 with ``Retry-After``. Read from the
source: an API module that writes an error ``JsonResponse`` itself, reads the header itself,
sets ``Retry-After`` itself or looks for a token in the query string fails here."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest
from django.test import RequestFactory

from core import api_edge

PLATFORM = Path(__file__).resolve().parents[2] / "platform"
API_MODULES = sorted(
    {*PLATFORM.glob("*/api.py"), PLATFORM / "recordings" / "auth.py"},
)
"""The rig, jobs and participant APIs (every app's ``api.py``) and the rig API's caller."""


def _status_is_error(call: ast.Call) -> bool:
    """Whether a ``JsonResponse(...)`` call answers an error: a dict with ``"error"``, a
    status of 400 or more, or a status that is not a constant (``exc.status``)."""
    first = call.args[0] if call.args else None
    if isinstance(first, ast.Dict) and any(
        isinstance(k, ast.Constant) and k.value == "error" for k in first.keys
    ):
        return True
    for keyword in call.keywords:
        if keyword.arg == "status":
            value = keyword.value
            return not isinstance(value, ast.Constant) or int(value.value) >= 400
    return False


def _problems(source: str) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
            if name == "JsonResponse" and _status_is_error(node):
                found.append(f"line {node.lineno}: an error JsonResponse (use core.api_edge)")
            # request.GET.get("token") / request.POST["access_token"] ...
            if (
                name == "get"
                and isinstance(func, ast.Attribute)
                and isinstance(func.value, ast.Attribute)
                and func.value.attr in ("GET", "POST", "COOKIES")
                and node.args
                and isinstance(node.args[0], ast.Constant)
                and "token" in str(node.args[0].value).lower()
            ):
                found.append(f"line {node.lineno}: a token read outside the header")
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            text = node.value.lower()
            if text in ("authorization", "http_authorization"):
                found.append(f"line {node.lineno}: reads the Authorization header itself")
            if text == "retry-after":
                found.append(f"line {node.lineno}: sets Retry-After itself")
    return found


def test_there_are_the_three_apis():
    names = {path.relative_to(PLATFORM).as_posix() for path in API_MODULES}
    assert {"recordings/api.py", "jobs/api.py", "studies/api.py"} <= names


@pytest.mark.parametrize("path", API_MODULES, ids=lambda p: p.relative_to(PLATFORM).as_posix())
def test_an_api_module_answers_errors_and_reads_tokens_through_the_edge(path):
    assert _problems(path.read_text()) == []


def test_the_checker_sees_an_api_that_writes_its_own_edge():
    source = """
def view(request):
    header = request.headers.get("Authorization", "")
    token = request.GET.get("token")
    if not header:
        return JsonResponse({"error": "no", "message": "no"}, status=401)
    if token:
        return JsonResponse({"detail": "x"}, status=exc.status)
    response = JsonResponse({"ok": True}, status=201)
    response["Retry-After"] = "3"
    return JsonResponse({"ok": True})
"""
    assert len(_problems(source)) == 5


def test_the_error_body_has_one_shape():
    response = api_edge.api_error(409, "duplicate", "uploaded before", field="file", recording=3)
    assert response.status_code == 409 and response["Cache-Control"] == "no-store"
    assert json.loads(response.content) == {
        "error": "duplicate",
        "field": "file",
        "detail": "uploaded before",
        "message": "uploaded before",
        "recording": 3,
    }
    # Extra fields never replace the four of the shape.
    assert api_edge.error_body("a", "b", error="x", detail="y")["error"] == "a"


def test_429_and_503_say_when_to_retry():
    for response, status, code in (
        (api_edge.too_many_requests(7, "slow down"), 429, "rate_limited"),
        (api_edge.unavailable(5, "busy"), 503, "unavailable"),
        (api_edge.unavailable(2, "busy", code="busy"), 503, "busy"),
    ):
        body = json.loads(response.content)
        assert response.status_code == status and body["error"] == code
        assert response["Retry-After"] == str(body["retry_after"])


def test_the_token_comes_from_the_header_only():
    factory = RequestFactory()
    assert api_edge.bearer_token(factory.get("/api/x", {"token": "t", "access_token": "t"})) == ""
    assert api_edge.authorization(factory.get("/api/x?token=t")) is None
    request = factory.get("/api/x", HTTP_AUTHORIZATION="Bearer  abc ")
    assert api_edge.bearer_token(request) == "abc"
    assert api_edge.bearer_token(request, schemes=("token",)) == ""
    token = factory.get("/api/x", HTTP_AUTHORIZATION="token abc")
    assert api_edge.authorization(token) == api_edge.Authorization("token", "abc")
    long = factory.get("/api/x", HTTP_AUTHORIZATION="Bearer " + "a" * 257)
    assert api_edge.bearer_token(long) == ""
    assert api_edge.authorization(factory.get("/", HTTP_AUTHORIZATION="Bearer")).token == ""


def _error_bodies(source: str) -> list[int]:
    """Lines where a dict literal with an ``"error"`` key is handed to ``JsonResponse`` or
    ``json.dumps``: an error body written by hand."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
        first = node.args[0] if node.args else None
        if (
            name in ("JsonResponse", "dumps")
            and isinstance(first, ast.Dict)
            and any(isinstance(k, ast.Constant) and k.value == "error" for k in first.keys)
        ):
            lines.append(node.lineno)
    return lines


def test_no_platform_module_writes_an_error_body_by_hand():
    """Middleware, handlers and views answer JSON errors with the edge's body too."""
    found = {
        path.relative_to(PLATFORM).as_posix(): lines
        for path in PLATFORM.rglob("*.py")
        if "migrations" not in path.parts and path.name != "api_edge.py"
        if (lines := _error_bodies(path.read_text()))
    }
    assert found == {}

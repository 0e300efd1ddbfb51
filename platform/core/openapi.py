"""The OpenAPI 3.1 document of every JSON endpoint: the rig API, the participant API, the
jobs API and the health check. Served at ``GET /api/openapi.json``; a test sends real
requests to each operation and checks every response body against the schema here
(``tests/platform/test_openapi.py``), so the document cannot drift from the code.
"""

from __future__ import annotations

from typing import Any

from django.http import JsonResponse

from games.sap import GAMES

VERSION = "1"


def _obj(properties: dict, required: tuple[str, ...] = (), **extra) -> dict:
    return {"type": "object", "properties": properties, "required": list(required), **extra}


NUMBER_OR_NULL = {"type": ["number", "null"]}
STRING_OR_NULL = {"type": ["string", "null"]}
INT_OR_NULL = {"type": ["integer", "null"]}


def _ref(name: str) -> dict:
    return {"$ref": f"#/components/schemas/{name}"}


SCHEMAS: dict[str, Any] = {
    "Error": _obj(
        {
            "error": {"type": "string", "description": "a stable code, e.g. 'not_found'"},
            "field": {"type": "string", "description": "the field at fault ('' if none)"},
            "detail": {"type": "string", "description": "what is wrong, for a person"},
            "message": {"type": "string", "description": "the same text as 'detail'"},
        },
        ("error", "field", "detail", "message"),
    ),
    "ParticipantError": _obj(
        {
            "error": {"type": "string"},
            "detail": {"type": "string"},
            "field": {"type": "string"},
            "message": {"type": "string", "description": "the same text as 'detail'"},
            "status": {"type": "string"},
            "retry_after": {"type": "integer"},
            "missing_moves": {"type": "integer"},
            "missing_surveys": {
                "type": "array",
                "items": {"type": "integer"},
                "description": "survey instances not yet held",
            },
        },
        ("error", "detail"),
    ),
    "Recording": _obj(
        {
            "id": {"type": "integer"},
            "subject": {"type": "string"},
            "game": {
                "type": ["string", "null"],
                "enum": [*GAMES, None],
                "description": "the game of ErrP Lab's sap/v1 markers; null for a recording "
                "of another task (its events mapped at upload)",
            },
            "task": {
                "type": "string",
                "description": "what its epochs are grouped by: the game, or the dataset's "
                "task (e.g. 'oddball')",
            },
            "event_mapping": {
                "type": ["object", "null"],
                "properties": {
                    "error": {"type": "array", "items": {"type": "string"}},
                    "correct": {"type": "array", "items": {"type": "string"}},
                },
                "description": "which of the file's own events are errors and which correct; "
                "null for sap/v1 markers",
            },
            "rig": STRING_OR_NULL,
            "format": {"type": "string"},
            "original_name": {"type": "string"},
            "sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"},
            "fingerprint": {
                "type": ["string", "null"],
                "description": "SHA-256 of the rate and EEG channel names, shared by every "
                "copy of the session in any format (copies are told by their signals)",
            },
            "simulated": {
                "type": "boolean",
                "description": "written by ErrP Lab's simulated observer (from the file, or "
                "the uploader's word)",
            },
            "provenance": {
                "type": "object",
                "description": "'source' (file, uploader or none), the file's description, "
                "'simulator' (subject, seed, montage) when the file says them",
            },
            "file_url": {"type": "string", "description": "the original file"},
            "size_bytes": {"type": "integer"},
            "sfreq": {"type": "number", "description": "Hz"},
            "n_channels": {"type": "integer"},
            "channels": {"type": "array", "items": {"type": "string"}},
            "duration_s": {"type": "number"},
            "n_markers": {"type": "integer"},
            "error_fraction": {"type": "number"},
            "recorded_at": STRING_OR_NULL,
            "uploaded_at": {"type": "string", "format": "date-time"},
            "url": {"type": "string"},
        },
        (
            "id",
            "subject",
            "game",
            "task",
            "format",
            "sha256",
            "sfreq",
            "n_channels",
            "n_markers",
            "simulated",
        ),
    ),  # fmt: skip
    "UploadRejected": _obj(
        {
            "error": {"type": "string"},
            "field": {"type": "string"},
            "message": {"type": "string"},
            "recording": {
                "type": "integer",
                "description": "the stored one (the same file, or the same session in any "
                "format), if the caller may see it",
            },
            "recording_url": {"type": "string", "description": "its page, with 'recording'"},
            "events": {
                "type": "object",
                "additionalProperties": {"type": "integer"},
                "description": "error 'no_markers': the file's events and their counts; send "
                "error_events and correct_events naming them",
            },
        },
        ("error", "message"),
    ),
    "RateLimited": _obj(
        {
            "error": {"type": "string", "enum": ["rate_limited"]},
            "detail": {"type": "string"},
            "retry_after": {"type": "integer", "description": "seconds (also Retry-After)"},
        },
        ("error", "detail", "retry_after"),
    ),
    "JobSummary": _obj(
        {
            "id": {"type": "integer"},
            "kind": {"type": "string"},
            "status": {
                "type": "string",
                "enum": ["queued", "running", "succeeded", "failed", "cancelled"],
            },
            "progress": {"type": "number", "minimum": 0, "maximum": 1},
            "message": {"type": "string"},
            "eta_seconds": NUMBER_OR_NULL,
            "log_tail": {"type": "string"},
            "error": {"type": "string"},
            "attempts": {"type": "integer"},
            "history": {"type": "string"},
            "worker": {"type": "string"},
            "finished": {"type": "boolean"},
            "created_at": {"type": "string", "format": "date-time"},
            "started_at": STRING_OR_NULL,
            "finished_at": STRING_OR_NULL,
            "duration_s": NUMBER_OR_NULL,
            "created_by": STRING_OR_NULL,
            "parent": INT_OR_NULL,
            "url": {"type": "string"},
        },
        ("id", "kind", "status", "progress", "finished", "created_at", "url"),
    ),
    "Job": {
        "allOf": [
            _ref("JobSummary"),
            _obj(
                {
                    "settings": {"type": "object"},
                    "result": {"type": ["object", "null"]},
                    "parts": {"type": "array", "items": {"type": "integer"}},
                    "files": {
                        "type": "array",
                        "items": _obj(
                            {
                                "name": {"type": "string"},
                                "size_bytes": {
                                    **INT_OR_NULL,
                                    "description": "null when storage has lost the file",
                                },
                                "url": {"type": "string"},
                            },
                            ("name", "size_bytes", "url"),
                        ),
                    },
                },
                ("settings", "result", "parts", "files"),
            ),
        ]
    },
    "JobStart": _obj(
        {
            "kind": {"type": "string", "description": "a kind of the jobs page, e.g. 'decoder'"},
            "settings": {"type": "object", "description": "the kind's settings (jobs page)"},
        },
        ("kind",),
        additionalProperties=False,
    ),
    "SessionState": _obj(
        {
            "session": {"type": "string"},
            "resume_code": {"type": "string"},
            "status": {"type": "string"},
            "study": {"type": "object"},
            "maze": {"type": "object"},
            "plan": {"type": "object"},
            "progress": {"type": "object"},
            "completion": {"type": ["object", "null"]},
        },
        ("session", "status", "study", "maze", "plan", "progress", "completion"),
    ),
    "RecordBatch": _obj(
        {
            "batch": {"type": "integer", "minimum": 1},
            "records": {
                "type": "array",
                "minItems": 1,
                "items": _obj(
                    {
                        "type": {"type": "string", "enum": ["move", "survey", "env", "frames"]},
                        "seq": {"type": "integer", "minimum": 1},
                    },
                    ("type", "seq"),
                ),
            },
        },
        ("batch", "records"),
    ),
    "RecordsAck": _obj(
        {
            "batch": {"type": "integer"},
            "stored": {"type": "integer"},
            "duplicates": {"type": "integer"},
            "acked": {"type": "array", "items": {"type": "integer"}},
        },
        ("batch", "stored", "duplicates", "acked"),
        additionalProperties=False,
    ),
    "Completion": _obj(
        {
            "status": {"type": "string"},
            "completion": _obj({"kind": {"enum": ["prolific", "mturk", "url", "none"]}}, ("kind",)),
        },
        ("status", "completion"),
    ),
    "JobEvent": _obj(
        {
            "id": {"type": "integer"},
            "kind": {"type": "string"},
            "status": {"type": "string"},
            "progress": {"type": "number"},
            "finished": {"type": "boolean"},
            "settings": {"type": "object"},
            "result": {"type": ["object", "null"]},
        },
        ("id", "kind", "status", "progress", "finished", "settings", "result"),
    ),
    "Workers": _obj(
        {
            "ok": {"type": "boolean"},
            "workers": {"type": "array"},
            "queues": {"type": "object"},
            "web": _obj({"ok": {"type": "boolean"}, "processes": {"type": "array"}}, ("ok",)),
        },
        ("ok", "queues", "web"),
    ),
    "LiveCounts": _obj(
        {
            name: {"type": "integer"}
            for name in (
                "active_now",
                "in_progress",
                "completed",
                "abandoned",
                "declined",
                "poor_timing",
                "moves",
                "surveys",
                "pilot_sessions",
            )
        }  # fmt: skip
        | {"at": {"type": "string", "format": "date-time"}},
        ("active_now", "in_progress", "completed", "moves", "surveys", "at"),
    ),
    "Health": _obj(
        {"status": {"type": "string"}, "checks": {"type": "object"}},
        ("status",),
    ),
    "FileFormats": _obj(
        {
            "formats": {
                "type": "array",
                "items": _obj(
                    {
                        "name": {"type": "string"},
                        "label": {"type": "string"},
                        "suffixes": {"type": "array", "items": {"type": "string"}},
                        "partners": {"type": "array", "items": {"type": "object"}},
                        "sidecars": {"type": "array", "items": {"type": "string"}},
                    },
                    ("name", "label", "suffixes", "partners", "sidecars"),
                ),
            },
            "upload_suffixes": {"type": "array", "items": {"type": "string"}},
            "zip_suffix": {"type": "string"},
            "bids": {"type": "object"},
        },
        ("formats", "upload_suffixes", "zip_suffix", "bids"),
    ),
}


def _json(schema_name: str, description: str) -> dict:
    return {
        "description": description,
        "content": {"application/json": {"schema": _ref(schema_name)}},
    }


def _errors(*codes: int, schema: str = "Error") -> dict:
    what = {
        400: "bad request: the field and the problem are named",
        401: "no or a wrong token",
        403: "the token may not do this",
        404: "not found (or not this caller's)",
        405: "method not allowed",
        409: "conflict with what is stored",
        410: "gone",
        413: "body too large",
        415: "not JSON",
        422: "refused as implausible",
        429: "rate limited (Retry-After)",
        503: "busy; retry",
    }
    return {str(c): _json(schema, what[c]) for c in codes}


TOKEN = [{"token": []}]
RATE_LIMITED = {"429": _json("RateLimited", "too many requests with this token or address")}
RECORDING_ID = {
    "name": "recording_id",
    "in": "path",
    "required": True,
    "schema": {"type": "integer"},
}
STAFF = [{"staffSession": []}]
STAFF_ONLY = {"302": {"description": "not logged in as staff: to the login page"}}
BEARER = [{"sessionBearer": []}]
JOB_ID = {"name": "job_id", "in": "path", "required": True, "schema": {"type": "integer"}}
SLUG = {"name": "slug", "in": "path", "required": True, "schema": {"type": "string"}}

PATHS: dict[str, Any] = {
    "/healthz": {
        "get": {
            "summary": "Platform health (details for staff)",
            "security": [],
            "responses": {
                "200": _json("Health", "healthy"),
                "429": _json("Health", "probed too often"),
                "503": _json("Health", "not healthy"),
            },
        }
    },
    "/jobs/{job_id}.json": {
        "get": {
            "summary": "A job's live state (what the job page's socket sends), staff session",
            "security": STAFF,
            "parameters": [JOB_ID],
            "responses": {
                "200": _json("JobEvent", "the job"),
                "404": {"description": "no such job"},
                **STAFF_ONLY,
            },
        }
    },
    "/jobs/workers.json": {
        "get": {
            "summary": "Celery workers, queue lengths and web processes, staff session",
            "security": STAFF,
            "responses": {"200": _json("Workers", "what is online"), **STAFF_ONLY},
        }
    },
    "/recordings/file-formats.json": {
        "get": {
            "summary": "The one table of recording files (endings, partners, side-cars) the "
            "upload page groups dropped files by, staff session",
            "security": STAFF,
            "responses": {"200": _json("FileFormats", "the table"), **STAFF_ONLY},
        }
    },
    "/staff/studies/{slug}/live.json": {
        "get": {
            "summary": "A study's live counts (its dashboard polls them), staff session",
            "security": STAFF,
            "parameters": [SLUG],
            "responses": {
                "200": _json("LiveCounts", "the counts"),
                "404": {"description": "no such study"},
                **STAFF_ONLY,
            },
        }
    },
    "/api/recordings/": {
        "get": {
            "summary": "The caller's recordings (a rig: its own; a jobs-API token or staff: "
            "all), newest first; any other parameter is refused",
            "security": TOKEN,
            "parameters": [
                {"name": "subject", "in": "query", "schema": {"type": "string"}},
                {
                    "name": "task",
                    "in": "query",
                    "schema": {"type": "string"},
                    "description": "a game or a dataset's task",
                },
                {
                    "name": "format",
                    "in": "query",
                    "schema": {"type": "string"},
                    "description": "fif, edf, brainvision, ...",
                },
                {
                    "name": "limit",
                    "in": "query",
                    "schema": {"type": "integer", "minimum": 1, "maximum": 500},
                },
            ],
            "responses": {
                "200": {
                    "description": "recordings",
                    "content": {
                        "application/json": {
                            "schema": _obj(
                                {"recordings": {"type": "array", "items": _ref("Recording")}},
                                ("recordings",),
                            )
                        }
                    },
                },
                **_errors(400, 401),
                **RATE_LIMITED,
            },
        },
        "post": {
            "summary": "Upload a recording (validated, normalised, stored once: once per file "
            "by SHA-256, once per session by its signals and events); a rig token or a staff "
            "session, not a jobs-API token",
            "security": TOKEN,
            "requestBody": {
                "required": True,
                "content": {
                    "multipart/form-data": {
                        "schema": _obj(
                            {
                                "file": {"type": "string", "format": "binary"},
                                "markers": {"type": "string", "format": "binary"},
                                "subject": {"type": "string"},
                                "game": {
                                    "type": "string",
                                    "enum": [*GAMES, "auto"],
                                    "description": "default auto: the markers' game",
                                },
                                "sfreq": {"type": "number"},
                                "board": {"type": "string"},
                                "error_events": {
                                    "type": "string",
                                    "description": "a file without sap/v1 markers: its events "
                                    "that are errors, comma-separated codes as the file has "
                                    "them ('target', 'S 96', '9*')",
                                },
                                "correct_events": {
                                    "type": "string",
                                    "description": "its events that are correct",
                                },
                                "task": {
                                    "type": "string",
                                    "description": "the dataset's task (default: the file "
                                    "name's task-<label>, else 'custom')",
                                },
                                "simulated": {
                                    "type": "string",
                                    "enum": ["true", "false"],
                                    "description": "the uploader's word (a simulator's FIF "
                                    "says so itself)",
                                },
                            },
                            ("file", "subject"),
                        )
                    }
                },
            },
            "responses": {
                "201": _json("Recording", "stored"),
                **_errors(401, 403),
                "400": _json(
                    "UploadRejected",
                    "refused: the field and the problem are named (a file without markers "
                    "lists its events)",
                ),
                "409": _json(
                    "UploadRejected",
                    "this file, or this session in another file or format, is stored already",
                ),
                "413": _json("Error", "larger than the upload limit"),
                "422": _json("UploadRejected", "not a valid recording: the problem is named"),
                **RATE_LIMITED,
                "503": _json("UploadRejected", "the server cannot read uploads safely now"),
                "507": _json("UploadRejected", "a storage quota would be passed"),
            },
        },
    },
    "/api/recordings/{recording_id}/": {
        "get": {
            "summary": "One of the caller's recordings",
            "security": TOKEN,
            "parameters": [RECORDING_ID],
            "responses": {
                "200": _json("Recording", "the recording"),
                **_errors(401, 404, 405),
                **RATE_LIMITED,
            },
        }
    },
    "/api/recordings/{recording_id}/file": {
        "get": {
            "summary": "One of the caller's recordings: the original file, as uploaded (a "
            "BrainVision recording: its .zip)",
            "security": TOKEN,
            "parameters": [RECORDING_ID],
            "responses": {
                "200": {
                    "description": "the file",
                    "content": {"application/octet-stream": {"schema": {"type": "string"}}},
                },
                **_errors(401, 404, 405),
                **RATE_LIMITED,
            },
        }
    },
    "/study/{slug}/api/session": {
        "get": {
            "summary": "The participant's session: plan, settings, what the server holds",
            "security": BEARER,
            "parameters": [SLUG, {"name": "resume", "in": "query", "schema": {"enum": ["1"]}}],
            "responses": {
                "200": _json("SessionState", "the session"),
                **_errors(401, 410, 429, 503, schema="ParticipantError"),
            },
        }
    },
    "/study/{slug}/api/records": {
        "post": {
            "summary": "A batch of moves, survey answers and timing reports (idempotent by seq)",
            "security": BEARER,
            "parameters": [SLUG],
            "requestBody": {
                "required": True,
                "content": {"application/json": {"schema": _ref("RecordBatch")}},
            },
            "responses": {
                "200": _json("RecordsAck", "what is now held (acked seqs)"),
                **_errors(400, 401, 405, 409, 413, 415, 429, 503, schema="ParticipantError"),
            },
        }
    },
    "/study/{slug}/api/complete": {
        "post": {
            "summary": "Close the session once every move and survey is held",
            "security": BEARER,
            "parameters": [SLUG],
            "responses": {
                "200": _json("Completion", "completed: where the participant goes"),
                **_errors(401, 405, 409, 422, 429, 503, schema="ParticipantError"),
            },
        }
    },
    "/api/jobs/": {
        "get": {
            "summary": "Top-level jobs, newest first",
            "security": TOKEN,
            "parameters": [
                {"name": "kind", "in": "query", "schema": {"type": "string"}},
                {"name": "status", "in": "query", "schema": {"type": "string"}},
                {"name": "by", "in": "query", "schema": {"type": "string"}},
                {"name": "limit", "in": "query", "schema": {"type": "integer", "maximum": 500}},
            ],
            "responses": {
                "200": {
                    "description": "jobs",
                    "content": {
                        "application/json": {
                            "schema": _obj(
                                {"jobs": {"type": "array", "items": _ref("JobSummary")}}, ("jobs",)
                            )
                        }
                    },
                },
                **_errors(400, 401),
                **RATE_LIMITED,
            },
        },
        "post": {
            "summary": "Start a job (a decoder or zero-shot job on two copies of one session "
            "is refused, 400 naming both)",
            "security": TOKEN,
            "requestBody": {
                "required": True,
                "content": {"application/json": {"schema": _ref("JobStart")}},
            },
            "responses": {
                "201": _json("Job", "started"),
                **_errors(400, 401, 405, 413),
                **RATE_LIMITED,
            },
        },
    },
    "/api/jobs/{job_id}/": {
        "get": {
            "summary": "A job: status, progress, settings, result, files",
            "security": TOKEN,
            "parameters": [JOB_ID],
            "responses": {
                "200": _json("Job", "the job"),
                **_errors(401, 404, 405),
                **RATE_LIMITED,
            },
        }
    },
    "/api/jobs/{job_id}/cancel": {
        "post": {
            "summary": "Ask a job to stop",
            "security": TOKEN,
            "parameters": [JOB_ID],
            "responses": {
                "202": _json("JobSummary", "cancellation asked"),
                **_errors(401, 404, 405),
                **RATE_LIMITED,
            },
        }
    },
    "/api/jobs/{job_id}/files/{name}": {
        "get": {
            "summary": "One of a job's files",
            "security": TOKEN,
            "parameters": [
                JOB_ID,
                {"name": "name", "in": "path", "required": True, "schema": {"type": "string"}},
            ],
            "responses": {
                "200": {
                    "description": "the file",
                    "content": {"application/octet-stream": {"schema": {"type": "string"}}},
                },
                **_errors(401, 404, 405),
                **RATE_LIMITED,
            },
        }
    },
}


def document() -> dict:
    """The OpenAPI document (a fresh dict)."""
    import copy

    return {
        "openapi": "3.1.0",
        "info": {
            "title": "ErrP Lab",
            "version": VERSION,
            "description": "Rig uploads, the browser study's participant API, and jobs for "
            "scripts. Rig and jobs tokens: 'Authorization: Token <token>' (manage.py "
            "rig_token NAME / api_token USER); a participant session: 'Authorization: "
            "Bearer <session token>'.",
        },
        "paths": copy.deepcopy(PATHS),
        "components": {
            "schemas": copy.deepcopy(SCHEMAS),
            "securitySchemes": {
                "token": {
                    "type": "apiKey",
                    "in": "header",
                    "name": "Authorization",
                    "description": "'Token <rig or jobs-API token>'",
                },
                "sessionBearer": {"type": "http", "scheme": "bearer"},
                "staffSession": {
                    "type": "apiKey",
                    "in": "cookie",
                    "name": "sessionid",
                    "description": "a logged-in staff account (the pages' own JSON)",
                },
            },
        },
    }


def openapi_view(request):
    """``GET /api/openapi.json``: the document (public: it holds no data)."""
    response = JsonResponse(document(), json_dumps_params={"indent": 1})
    response["Cache-Control"] = "public, max-age=300"
    return response

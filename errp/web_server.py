"""Daphne, as ``errp serve`` and the test fixtures start it, with an access log that keeps
no query-string values.

Study links carry crowd-worker ids in their query strings (``PROLIFIC_PID``, ``workerId``,
...), which must never be stored in the clear; Daphne's own access log writes whole URIs.
This runs Daphne's command line unchanged except that every access-log line has its query
values replaced by ``-`` (the parameter names stay, so a log still says which link was used).

    python -m errp.web_server -b 127.0.0.1 -p 8000 config.asgi:application
"""

from __future__ import annotations

import re

from daphne import access, cli

_QUERY_VALUE = re.compile(r'([?&][^=&\s#"]+)=[^&\s#"]*')


def redact_query(text: str) -> str:
    """``text`` with every ``name=value`` of a query string written ``name=-``."""
    return _QUERY_VALUE.sub(r"\1=-", text)


class RedactingAccessLog(access.AccessLogGenerator):
    """Daphne's access log, query values removed."""

    def write_entry(self, host, date, request, status=None, length=None, ident=None, user=None):
        super().write_entry(host, date, redact_query(request), status, length, ident, user)


def main() -> None:
    cli.AccessLogGenerator = RedactingAccessLog  # what Daphne's CLI instantiates
    cli.CommandLineInterface.entrypoint()


if __name__ == "__main__":
    main()

"""A Content-Security-Policy on every page that does not set its own (the study pages set a
stricter one): scripts and styles from this site only, no framing, forms to this site.

Staff pages are where an injected script would do most harm (a staff session can start jobs
and read every recording); the templates load every script from ``/static/`` and inline no
code, so the policy costs them nothing. The admin is left to Django (it inlines some code).
"""

from __future__ import annotations

STAFF_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; connect-src 'self'; font-src 'self'; object-src 'none'; "
    "base-uri 'self'; form-action 'self'; frame-ancestors 'none'"
)


class ContentSecurityPolicyMiddleware:
    def __init__(self, get_response):
        self.get_response = get_response

    def __call__(self, request):
        response = self.get_response(request)
        html = response.get("Content-Type", "").startswith("text/html")
        if (
            html
            and "Content-Security-Policy" not in response
            and not request.path.startswith("/admin/")
        ):
            response["Content-Security-Policy"] = STAFF_CSP
        return response

"""Settings of the ErrP Lab platform, read from the environment with safe defaults.

Environment variables
---------------------
DJANGO_SECRET_KEY   secret key; when unset one is generated once and kept in ``var/secret_key``.
DJANGO_DEBUG        ``1`` turns debug on (off by default).
DJANGO_ALLOWED_HOSTS comma-separated host names (default ``127.0.0.1,localhost``).
DATABASE_URL        e.g. ``postgres://user@127.0.0.1:5432/errp``; default SQLite ``var/errp.sqlite3``.
REDIS_URL           broker, results and channel layer (default the private Redis of ``make run``,
                    ``redis://127.0.0.1:6390/0``).
ERRP_VAR_DIR        run-time state folder (default ``<repo>/var``).
ERRP_DB_POOL_SIZE   PostgreSQL: connections each web process keeps in its pool (Django's native
                    psycopg pool; default 8; ``0`` opens a connection per request instead).
                    The participant gate of each web process is sized to it. Celery workers
                    and commands connect per use (a pool's threads do not survive a fork).
ERRP_PG_SERVER_SIDE_BINDING PostgreSQL: ``1`` (default) binds parameters on the server
                    (psycopg's server-side binding and prepared statements); ``0`` quotes
                    them into the SQL on the client, as Django does by default.
ERRP_DB_IDLE_IN_TRANSACTION_S PostgreSQL: a session idle this long inside a transaction is
                    ended, its locks freed (default ``ERRP_JOB_STALE_AFTER``; ``0`` never).
ERRP_SQLITE_JOURNAL SQLite's journal mode (default ``WAL``; ``DELETE`` is SQLite's own default).
ERRP_TRUSTED_PROXIES comma-separated proxy addresses / networks whose ``X-Forwarded-For`` names
                    the client for the rate limits (default none: the header is ignored).
ERRP_LOGIN_FAILURE_LIMIT wrong staff passwords in a row that lock the account name, and
                    separately the address, for the cool-off (default 10).
ERRP_LOGIN_COOLOFF_MINUTES the staff login's cool-off (default 15).
ERRP_API_TOKEN_RATE requests per token to the rig and jobs APIs, "N/SECONDS" (default 600/60).
ERRP_API_ADDRESS_RATE requests per client address to those APIs (default 1200/60).
ERRP_BEHIND_TLS_PROXY ``1`` behind a TLS-terminating reverse proxy: secure cookies, HSTS
                    (``ERRP_HSTS_SECONDS``, default a year), HTTPS redirect, the proxy's
                    ``X-Forwarded-Proto`` trusted; ``manage.py check --deploy`` is then clean.
ERRP_MEDIA_STORAGE  where uploaded sessions and job files are kept: ``filesystem`` (default,
                    ``var/media``) or ``s3`` (any S3-compatible store, through django-storages,
                    an optional extra: ``pip install -e '.[s3]'``). With ``s3``:
ERRP_S3_BUCKET      the bucket (required; ``AWS_STORAGE_BUCKET_NAME`` is read too).
ERRP_S3_ENDPOINT_URL e.g. ``http://127.0.0.1:9000`` for MinIO / Ceph / Garage (``AWS_S3_ENDPOINT_URL``);
                    unset: Amazon S3.
ERRP_S3_REGION      region name (``AWS_S3_REGION_NAME`` / ``AWS_DEFAULT_REGION``).
ERRP_S3_PREFIX      key prefix inside the bucket (default ``errp-lab``).
ERRP_MEDIA_CACHE_MB with ``s3``: local disk kept for downloads of the sessions the session page
                    shows (default 4096; ``var/media-cache``, least recently used trimmed).
AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY (and AWS_SESSION_TOKEN, AWS_PROFILE ...) are read by
                    boto3 itself, never copied into the settings.
"""

import os
import secrets
from datetime import timedelta

import dj_database_url

from errp.paths import REPO_ROOT, var_dir

VAR_DIR = var_dir()


def _secret(env_var: str, file_name: str, length: int = 50) -> str:
    """The secret in ``env_var``, else one generated once and kept in ``var/<file_name>``."""
    if os.environ.get(env_var):
        return os.environ[env_var]
    path = VAR_DIR / file_name
    if not path.exists():
        # O_EXCL: two processes starting at once never overwrite each other's secret.
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            pass
        else:
            with os.fdopen(fd, "w") as handle:
                handle.write(secrets.token_urlsafe(length))
    return path.read_text().strip()


SECRET_KEY = _secret("DJANGO_SECRET_KEY", "secret_key")
DEBUG = os.environ.get("DJANGO_DEBUG", "") == "1"
ALLOWED_HOSTS = [
    h.strip() for h in os.environ.get("DJANGO_ALLOWED_HOSTS", "127.0.0.1,localhost").split(",")
]
CSRF_TRUSTED_ORIGINS = [
    o for o in os.environ.get("DJANGO_CSRF_TRUSTED_ORIGINS", "").split(",") if o.strip()
]

INSTALLED_APPS = [
    "daphne",  # first: its runserver serves ASGI
    "django.contrib.admin",
    "django.contrib.auth",
    "django.contrib.contenttypes",
    "django.contrib.sessions",
    "django.contrib.messages",
    "django.contrib.staticfiles",
    "channels",
    "axes",  # staff login: failures per account name and per address (core.staff_login)
    "core",
    "jobs",
    "dashboards",
    "recordings",
    "studies",
]

MIDDLEWARE = [
    "django.middleware.security.SecurityMiddleware",
    "whitenoise.middleware.WhiteNoiseMiddleware",
    "django.contrib.sessions.middleware.SessionMiddleware",
    "django.middleware.common.CommonMiddleware",
    "django.middleware.csrf.CsrfViewMiddleware",
    "django.contrib.auth.middleware.AuthenticationMiddleware",
    "django.contrib.messages.middleware.MessageMiddleware",
    "django.middleware.clickjacking.XFrameOptionsMiddleware",
    "core.security.ContentSecurityPolicyMiddleware",
    # Per-caller limits of the token APIs (/api/recordings/, /api/jobs/), before any view.
    "core.ratelimit.TokenRateLimitMiddleware",
    # Last: turns a locked-out staff login into core.views.staff_locked_out's page.
    "axes.middleware.AxesMiddleware",
]

ROOT_URLCONF = "config.urls"
ASGI_APPLICATION = "config.asgi.application"
WSGI_APPLICATION = "config.wsgi.application"

TEMPLATES = [
    {
        "BACKEND": "django.template.backends.django.DjangoTemplates",
        "DIRS": [REPO_ROOT / "frontend" / "templates"],
        "APP_DIRS": True,
        "OPTIONS": {
            "context_processors": [
                "django.template.context_processors.request",
                "django.contrib.auth.context_processors.auth",
                "django.contrib.messages.context_processors.messages",
            ],
        },
    },
]

DATABASES = {
    "default": dj_database_url.parse(
        os.environ.get("DATABASE_URL") or f"sqlite:///{VAR_DIR / 'errp.sqlite3'}",
        conn_max_age=0,
    )
}
DB_POOL_SIZE = int(os.environ.get("ERRP_DB_POOL_SIZE", "8"))
SQLITE_JOURNAL = os.environ.get("ERRP_SQLITE_JOURNAL", "WAL").upper()
if SQLITE_JOURNAL not in ("WAL", "DELETE", "TRUNCATE", "PERSIST"):
    raise ValueError(f"ERRP_SQLITE_JOURNAL={SQLITE_JOURNAL!r}: use WAL, DELETE, TRUNCATE, PERSIST")
if DATABASES["default"]["ENGINE"] == "django.db.backends.sqlite3":
    # Web process and workers write concurrently: wait for the lock instead of failing. A
    # transaction takes the write lock when it begins (IMMEDIATE): a deferred one that reads,
    # then writes, fails at once with "database is locked" when another holds the lock
    # (SQLite cannot wait on a lock upgrade), which restarted long RL parts mid-run.
    # WAL: readers never wait for the writer and a commit appends instead of rewriting the
    # journal (the load benchmark's SQLite rows). synchronous stays FULL: an acknowledged
    # participant record survives a power cut.
    # core.sqlite_backend: Django's, with transactions taking turns through a flock (one
    # writer across every process of this machine, without the busy handler's sleeps).
    DATABASES["default"]["ENGINE"] = "core.sqlite_backend"
    DATABASES["default"]["OPTIONS"] = {
        "timeout": float(os.environ.get("ERRP_SQLITE_TIMEOUT_S", "20")),  # wait for a turn
        "transaction_mode": "IMMEDIATE",
        "init_command": f"PRAGMA journal_mode={SQLITE_JOURNAL};",
    }
    # A file, not memory, so that workers and Daphne started by tests share the test database.
    DATABASES["default"]["TEST"] = {"NAME": str(VAR_DIR / "test-errp.sqlite3")}
elif (
    DATABASES["default"]["ENGINE"] == "django.db.backends.postgresql"
    and DB_POOL_SIZE > 0
    and os.environ.get("ERRP_WEB_NAME")  # set by errp.processes.web_process
):
    # A request borrows an open connection instead of opening one (a new PostgreSQL backend
    # per request cost more than the participant API's whole batch). The pool needs
    # CONN_MAX_AGE 0; a request waits at most 10 s for a connection, then fails as busy.
    DATABASES["default"].setdefault("OPTIONS", {})["pool"] = {
        "min_size": 1,
        "max_size": DB_POOL_SIZE,
        "timeout": 10,
    }
if DATABASES["default"]["ENGINE"] == "django.db.backends.postgresql" and (
    os.environ.get("ERRP_PG_SERVER_SIDE_BINDING", "1") == "1"
):
    # Parameters travel apart from the statement (psycopg quotes nothing into the SQL, and
    # repeats of a statement are prepared once per connection): 12.7 -> 11.1 ms of web CPU a
    # request in the load benchmark (300 participants, one run each). Behind a PgBouncer in
    # transaction mode older than 1.21, set it to 0.
    DATABASES["default"].setdefault("OPTIONS", {})["server_side_binding"] = True
DEFAULT_AUTO_FIELD = "django.db.models.BigAutoField"

AUTH_PASSWORD_VALIDATORS = [
    {"NAME": "django.contrib.auth.password_validation.UserAttributeSimilarityValidator"},
    {"NAME": "django.contrib.auth.password_validation.MinimumLengthValidator"},
    {"NAME": "django.contrib.auth.password_validation.CommonPasswordValidator"},
]
if os.environ.get("ERRP_TEST_FAST_PASSWORD_HASHER") == "1":
    # Test runs only (set by errp.testing): the real hasher's deliberate slowness would make
    # every login in the suite cost a third of a second.
    PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
AUTHENTICATION_BACKENDS = [
    "core.staff_login.StaffLoginThrottle",  # first: a locked name or address goes no further
    "django.contrib.auth.backends.ModelBackend",
]
# django-axes (core.staff_login): a name or an address with AXES_FAILURE_LIMIT wrong passwords
# in a row is locked for the cool-off (every failure during it starts it again); a right
# password resets the count. Attempts are kept in the database, so every web process and
# host sees the same counts.
AXES_FAILURE_LIMIT = int(os.environ.get("ERRP_LOGIN_FAILURE_LIMIT", "10"))
AXES_COOLOFF_TIME = timedelta(minutes=float(os.environ.get("ERRP_LOGIN_COOLOFF_MINUTES", "15")))
AXES_LOCKOUT_PARAMETERS = ["username", "ip_address"]  # either one locks: not only the pair
AXES_RESET_ON_SUCCESS = True
AXES_USERNAME_CALLABLE = "core.staff_login.throttled_username"
AXES_CLIENT_IP_CALLABLE = "core.staff_login.throttled_address"  # XFF only via a trusted proxy
AXES_LOCKOUT_CALLABLE = "core.views.staff_locked_out"
AXES_HTTP_RESPONSE_CODE = 429
AXES_SENSITIVE_PARAMETERS = ["password", "csrfmiddlewaretoken"]
LOGIN_URL = "login"
LOGIN_REDIRECT_URL = "dashboards:index"
LOGOUT_REDIRECT_URL = "core:landing"

LANGUAGE_CODE = "en-us"
TIME_ZONE = "UTC"
USE_I18N = True
USE_TZ = True

STATIC_URL = "static/"
STATICFILES_DIRS = [REPO_ROOT / "frontend" / "static"]
STATIC_ROOT = VAR_DIR / "static"
STATIC_ROOT.mkdir(exist_ok=True)  # WhiteNoise warns about a missing one on every start
WHITENOISE_USE_FINDERS = True  # serve straight from the source folders: no collectstatic step
MEDIA_ROOT = VAR_DIR / "media"
STORAGES = {
    "default": {"BACKEND": "django.core.files.storage.FileSystemStorage"},
    "staticfiles": {"BACKEND": "django.contrib.staticfiles.storage.StaticFilesStorage"},
}
MEDIA_STORAGE = os.environ.get("ERRP_MEDIA_STORAGE", "filesystem").strip().lower() or "filesystem"


def _s3_storage(env) -> dict:
    """``STORAGES["default"]`` for django-storages' S3 backend, from the environment."""
    from django.core.exceptions import ImproperlyConfigured

    bucket = env.get("ERRP_S3_BUCKET") or env.get("AWS_STORAGE_BUCKET_NAME")
    if not bucket:
        raise ImproperlyConfigured(
            "ERRP_MEDIA_STORAGE=s3 needs the bucket in ERRP_S3_BUCKET (or AWS_STORAGE_BUCKET_NAME)"
        )
    options = {
        "bucket_name": bucket,
        "location": env.get("ERRP_S3_PREFIX", "errp-lab").strip("/"),
        "default_acl": None,  # the bucket's policy decides; never public-read
        "querystring_auth": True,  # downloads go through the staff views anyway
        "file_overwrite": False,  # a key that exists is never replaced silently
    }
    endpoint = env.get("ERRP_S3_ENDPOINT_URL") or env.get("AWS_S3_ENDPOINT_URL")
    if endpoint:
        options["endpoint_url"] = endpoint
    region = (
        env.get("ERRP_S3_REGION") or env.get("AWS_S3_REGION_NAME") or env.get("AWS_DEFAULT_REGION")
    )
    if region:
        options["region_name"] = region
    return {"BACKEND": "storages.backends.s3.S3Storage", "OPTIONS": options}


if MEDIA_STORAGE == "s3":
    STORAGES["default"] = _s3_storage(os.environ)
elif MEDIA_STORAGE != "filesystem":
    from django.core.exceptions import ImproperlyConfigured

    raise ImproperlyConfigured(
        f"ERRP_MEDIA_STORAGE must be 'filesystem' or 's3', got {MEDIA_STORAGE!r}"
    )
FILE_UPLOAD_TEMP_DIR = VAR_DIR / "tmp"  # on the same disk as MEDIA_ROOT: uploads move, not copy
FILE_UPLOAD_TEMP_DIR.mkdir(exist_ok=True)
RECORDINGS_MAX_UPLOAD_BYTES = int(os.environ.get("ERRP_MAX_UPLOAD_MB", "2048")) * 1024**2
# Request bodies (core.body_limits): larger than this only with a credential checked first.
ANONYMOUS_MAX_BODY_BYTES = 64 * 1024
JOBS_API_MAX_BODY_BYTES = 1024**2  # a jobs-API token's bodies (a job's settings)
# Anonymous WebSockets open at once (core.ws_limits), per client address and per web process.
WS_ANONYMOUS_PER_ADDRESS = int(os.environ.get("ERRP_WS_ANONYMOUS_PER_ADDRESS", "64"))
WS_ANONYMOUS_TOTAL = int(os.environ.get("ERRP_WS_ANONYMOUS_TOTAL", "512"))
# On a remote storage, downloads of sessions the session page reads again (core.media).
MEDIA_CACHE_DIR = VAR_DIR / "media-cache"
MEDIA_CACHE_BYTES = int(os.environ.get("ERRP_MEDIA_CACHE_MB", "4096")) * 1024**2


def _line_freq(value: str) -> float | None:
    if not value.strip():
        return None
    try:
        hz = float(value)
    except ValueError:
        hz = 0.0
    if hz not in (50.0, 60.0):
        from django.core.exceptions import ImproperlyConfigured

        raise ImproperlyConfigured(f"ERRP_LINE_FREQ_HZ must be 50 or 60 (Hz), got {value!r}")
    return hz


# What BIDS exports say about where the lab records (n/a when unset: never guessed).
RECORDINGS_LINE_FREQ_HZ = _line_freq(os.environ.get("ERRP_LINE_FREQ_HZ", ""))
RECORDINGS_EEG_REFERENCE = os.environ.get("ERRP_EEG_REFERENCE", "").strip()[:100] or None

SESSION_COOKIE_HTTPONLY = True
CSRF_COOKIE_HTTPONLY = False
X_FRAME_OPTIONS = "DENY"
SECURE_CONTENT_TYPE_NOSNIFF = True
SECURE_REFERRER_POLICY = "same-origin"

# Behind a TLS-terminating proxy (deploy/, the README's "one machine -> several"): trust its
# X-Forwarded-Proto, redirect plain HTTP, send cookies over HTTPS only and ask browsers for
# HTTPS for a year (HSTS). Off by default: `make run` serves plain HTTP on loopback.
BEHIND_TLS_PROXY = os.environ.get("ERRP_BEHIND_TLS_PROXY", "") == "1"
TRUSTED_PROXIES = [
    item.strip() for item in os.environ.get("ERRP_TRUSTED_PROXIES", "").split(",") if item.strip()
]
"""Reverse proxies whose X-Forwarded-For names the client (core.clients.client_address)."""
if BEHIND_TLS_PROXY:
    SECURE_PROXY_SSL_HEADER = ("HTTP_X_FORWARDED_PROTO", "https")
    SECURE_SSL_REDIRECT = True
    SECURE_REDIRECT_EXEMPT = [r"^healthz$"]  # a load balancer probes the backends over HTTP
    SESSION_COOKIE_SECURE = True
    CSRF_COOKIE_SECURE = True
    SECURE_HSTS_SECONDS = int(os.environ.get("ERRP_HSTS_SECONDS", str(365 * 24 * 3600)))
    SECURE_HSTS_INCLUDE_SUBDOMAINS = os.environ.get("ERRP_HSTS_SUBDOMAINS", "1") == "1"
    # Preloading is the deployer's decision (hard to undo; hstspreload.org): not by default.
    SECURE_HSTS_PRELOAD = os.environ.get("ERRP_HSTS_PRELOAD", "") == "1"
    if not SECURE_HSTS_PRELOAD:
        SILENCED_SYSTEM_CHECKS = ["security.W021"]

# --- Redis: broker, results, channel layer ------------------------------------------------
REDIS_URL = os.environ.get("REDIS_URL", "redis://127.0.0.1:6390/0")

CHANNEL_LAYERS = {
    "default": {
        "BACKEND": "channels_redis.core.RedisChannelLayer",
        "CONFIG": {"hosts": [REDIS_URL]},
    }
}

# --- Celery ---------------------------------------------------------------------------------
CELERY_BROKER_URL = REDIS_URL
CELERY_RESULT_BACKEND = REDIS_URL
CELERY_TASK_SERIALIZER = "json"
CELERY_RESULT_SERIALIZER = "json"
CELERY_ACCEPT_CONTENT = ["json"]  # never pickle: a broker message is untrusted input
CELERY_RESULT_ACCEPT_CONTENT = ["json"]
CELERY_TASK_ACKS_LATE = True  # a task is acknowledged after it ran, so a dead worker's is redone
CELERY_TASK_REJECT_ON_WORKER_LOST = True
CELERY_WORKER_PREFETCH_MULTIPLIER = 1  # long jobs: do not hoard tasks another worker could run
# Queues: jobs.broker owns their names and gives the app its default queue (jobs.apps); each
# job is sent to its kind's queue (jobs.kinds.JobKind.queue), so a long RL sweep waits in its
# own queue and decoder jobs are not stuck behind it.
JOBS_STALE_AFTER_S = float(os.environ.get("ERRP_JOB_STALE_AFTER", "600"))
"""A running job whose worker process has not beaten for this long (it beats every few
seconds, whatever the job does) is checked with Celery and, if its task runs nowhere, queued
again or failed (jobs.services.job_reap_stale)."""
JOBS_RECONCILE_EVERY_S = float(
    os.environ.get("ERRP_JOBS_RECONCILE_EVERY_S", str(min(60.0, max(1.0, JOBS_STALE_AFTER_S / 4))))
)
"""Every worker checks this often (one at a time, by a lease in Redis) for jobs whose worker
was lost and queued jobs whose broker message vanished (jobs.tasks.reconcile_once). By
default a quarter of ``JOBS_STALE_AFTER_S``, at most 60 s: a lost worker is found out within
about 1.25 times the threshold, not the threshold plus a fixed minute."""
if DATABASES["default"]["ENGINE"] == "django.db.backends.postgresql":
    # A process frozen inside a transaction (SIGSTOP, a debugger, a machine that stalls) keeps
    # its row locks for ever. PostgreSQL ends a session that has sat in a transaction without
    # a statement this long: the threshold after which its worker counts as lost anyway. No
    # part of the platform keeps a transaction open while it computes; set
    # ERRP_DB_IDLE_IN_TRANSACTION_S=0 to turn it off.
    _idle_s = float(os.environ.get("ERRP_DB_IDLE_IN_TRANSACTION_S", str(JOBS_STALE_AFTER_S)))
    if _idle_s > 0:
        _options = DATABASES["default"].setdefault("OPTIONS", {})
        _options["options"] = (
            _options.get("options", "")
            + f" -c idle_in_transaction_session_timeout={max(1000, int(_idle_s * 1000))}"
        ).strip()
CELERY_TASK_TRACK_STARTED = True
CELERY_RESULT_EXPIRES = 24 * 3600
CELERY_BROKER_CONNECTION_RETRY_ON_STARTUP = True
CELERY_BROKER_TRANSPORT_OPTIONS = {"visibility_timeout": 6 * 3600}
CELERY_TIMEZONE = TIME_ZONE

LOGGING = {
    "version": 1,
    "disable_existing_loggers": False,
    "formatters": {"plain": {"format": "%(asctime)s %(levelname)s %(name)s: %(message)s"}},
    "handlers": {"console": {"class": "logging.StreamHandler", "formatter": "plain"}},
    "root": {"handlers": ["console"], "level": os.environ.get("ERRP_LOG_LEVEL", "INFO")},
    "loggers": {"django": {"level": "INFO"}},
}

# --- studies ---------------------------------------------------------------------------------
# The browser manual-labelling study (platform/studies). Environment variables:
# ERRP_PARTICIPANT_KEY_SECRET  secret of the participant-key HMAC (default: generated once into
#                              var/participant_key_secret); changing it breaks "one take per
#                              worker" for past participants, so keep it with the database.
# ERRP_STUDY_API_RATE          participant API requests per token, "N/SECONDS" (default 240/60).
# ERRP_STUDY_API_ADDRESS_RATE  participant API requests per client address (default 12000/60).
# ERRP_STUDY_ENTRY_RATE        entry/consent/resume requests per client address (default
#                              1200/60: a room of a few hundred behind one NAT gets in).
# ERRP_STUDY_START_RATE        new sessions (consents) per client address (default 300/60).
# ERRP_STUDY_MTURK_SUBMIT_HOSTS comma-separated origins allowed as turkSubmitTo.
# ERRP_STUDY_DB_CONCURRENCY    participant requests that use the database at once, per web
#                              process (default 16; the rest wait, see studies/db_gate.py).


def _rate(value: str) -> tuple[int, int]:
    count, _, seconds = value.partition("/")
    return int(count), int(seconds or 60)


STUDIES_KEY_SECRET = _secret("ERRP_PARTICIPANT_KEY_SECRET", "participant_key_secret", 48)
STUDIES_RATE_LIMITS = {
    "api": _rate(os.environ.get("ERRP_STUDY_API_RATE", "240/60")),
    # A room behind one NAT shares an address: 300 participants sending a batch every 5 s
    # and reloading now and then stay well inside 12000 a minute; one bot token cannot.
    "api_address": _rate(os.environ.get("ERRP_STUDY_API_ADDRESS_RATE", "12000/60")),
    # Entry, consent and resume per address: a class of 300 arriving within a minute from
    # one address (each an entry page, a consent and a reload or two) gets in; those past it
    # see "please retry in N s", never a failed start (deploy/README.md).
    "entry": _rate(os.environ.get("ERRP_STUDY_ENTRY_RATE", "1200/60")),
    # New sessions (consents) per address: a room of 300 a minute behind one NAT.
    "start": _rate(os.environ.get("ERRP_STUDY_START_RATE", "300/60")),
    # anonymous /healthz (monitoring probes): a minimal status, a few per second per address
    "health": _rate(os.environ.get("ERRP_HEALTH_RATE", "60/60")),
}
API_RATE_LIMITS = {
    "token": _rate(os.environ.get("ERRP_API_TOKEN_RATE", "600/60")),
    "address": _rate(os.environ.get("ERRP_API_ADDRESS_RATE", "1200/60")),
}
"""The rig and jobs APIs per caller (core.ratelimit.TokenRateLimitMiddleware)."""
HEALTH_ROUNDTRIP_CACHE_S = float(os.environ.get("ERRP_HEALTH_ROUNDTRIP_CACHE_S", "5"))
"""The job round trip of /healthz is made at most this often per web process (one queued
ping, not one per caller); callers in between get the last answer."""
# /healthz (core.health): one worker broadcast per this many seconds across web processes;
# degraded below this much free disk, or when the database takes no write within this.
HEALTH_WORKERS_CACHE_S = float(os.environ.get("ERRP_HEALTH_WORKERS_CACHE_S", "10"))
HEALTH_MIN_FREE_MB = float(os.environ.get("ERRP_HEALTH_MIN_FREE_MB", "1024"))
HEALTH_DB_WRITE_TIMEOUT_S = float(os.environ.get("ERRP_HEALTH_DB_WRITE_TIMEOUT_S", "1"))
STUDIES_MTURK_SUBMIT_HOSTS = [
    h.strip().rstrip("/")
    for h in os.environ.get(
        "ERRP_STUDY_MTURK_SUBMIT_HOSTS", "https://www.mturk.com,https://workersandbox.mturk.com"
    ).split(",")
    if h.strip()
]
STUDIES_PROLIFIC_COMPLETE_URL = "https://app.prolific.com/submissions/complete?cc={code}"
STUDIES_MAX_BATCH_BYTES = 256 * 1024
STUDIES_POOR_TIMING = {
    "min_refresh_hz": 50.0,  # slower screens cannot show a 0.5 s pace cleanly
    "max_frame_sd_ms": 4.0,  # frame-interval SD above this: an overloaded machine
    "max_dropped_fraction": 0.05,  # more than 5 % of frames dropped
    "max_late_onset_fraction": 0.02,  # moves painted a frame or more late
    "max_timer_resolution_ms": 1.0,  # coarse timers (no cross-origin isolation and clamping)
}
# At most as many participant requests work at once as the pool has connections, so none of
# them waits inside the pool (the gate answers 503 + Retry-After instead, which the page
# handles); SQLite has one writer at a time whatever the number.
STUDIES_DB_CONCURRENCY = int(
    os.environ.get("ERRP_STUDY_DB_CONCURRENCY", str(DB_POOL_SIZE if DB_POOL_SIZE > 0 else 16))
)
STUDIES_DB_WAIT_S = 20.0
# Participant page loads that admit or reload someone (entry, consent, resume, the study
# page) working at once per web process, within the gate above: a burst of arrivals waits
# among itself instead of delaying everyone's records (``studies.db_gate``).
STUDIES_ARRIVAL_CONCURRENCY = int(os.environ.get("ERRP_STUDY_ARRIVAL_CONCURRENCY", "1"))

"""Settings come from the environment, with safe defaults."""

import ast
import os
import subprocess
import sys

import pytest

from errp.paths import PLATFORM_DIR, REPO_ROOT


def _settings_in_subprocess(env_extra: dict[str, str], expression: str):
    inherited = ("DJANGO_", "DATABASE_URL", "REDIS_URL", "ERRP_")
    env = {k: v for k, v in os.environ.items() if not k.startswith(inherited)}
    env.update(env_extra)
    env["PYTHONPATH"] = os.pathsep.join([str(PLATFORM_DIR), str(REPO_ROOT)])
    code = f"import config.settings as s; print(repr(({expression})))"
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return ast.literal_eval(result.stdout.strip())


def test_a_secret_key_is_generated_once_and_kept_private(tmp_path):
    env = {"ERRP_VAR_DIR": str(tmp_path)}
    first = _settings_in_subprocess(env, "s.SECRET_KEY")
    second = _settings_in_subprocess(env, "s.SECRET_KEY")
    assert first == second and len(first) >= 50
    key_file = tmp_path / "secret_key"
    assert key_file.read_text().strip() == first
    assert key_file.stat().st_mode & 0o077 == 0


def test_environment_overrides_secret_debug_and_database(tmp_path):
    env = {
        "ERRP_VAR_DIR": str(tmp_path),
        "DJANGO_SECRET_KEY": "from-the-environment",
        "DJANGO_DEBUG": "1",
        "DATABASE_URL": "postgres://lab@db.example:5433/errp",
    }
    out = _settings_in_subprocess(
        env,
        "s.SECRET_KEY, s.DEBUG, s.DATABASES['default']['ENGINE'], s.DATABASES['default']['PORT']",
    )
    assert out == ("from-the-environment", True, "django.db.backends.postgresql", 5433)
    assert not (tmp_path / "secret_key").exists()


def test_defaults_are_safe(tmp_path):
    out = _settings_in_subprocess(
        {"ERRP_VAR_DIR": str(tmp_path)},
        "s.DEBUG, s.ALLOWED_HOSTS, s.DATABASES['default']['ENGINE'], s.REDIS_URL",
    )
    assert out == (
        False,
        ["127.0.0.1", "localhost"],
        "core.sqlite_backend",  # Django's SQLite backend with writer turns
        "redis://127.0.0.1:6390/0",
    )


def test_celery_speaks_json_only_and_acknowledges_late(settings):
    from config.celery import app

    assert app.conf.task_serializer == "json"
    assert app.conf.result_serializer == "json"
    assert list(app.conf.accept_content) == ["json"]
    assert app.conf.task_acks_late is True
    assert app.conf.task_reject_on_worker_lost is True
    assert app.conf.worker_prefetch_multiplier == 1


def test_the_celery_app_is_loaded_with_django():
    import config

    config.celery_app.loader.import_default_modules()  # what a worker does at start
    assert config.celery_app.main == "errp"
    assert "jobs.tasks.ping" in config.celery_app.tasks


def test_tests_never_use_the_var_folder_or_redis_of_make_run(settings):
    assert settings.VAR_DIR != REPO_ROOT / "var"
    assert not settings.REDIS_URL.endswith(":6390/0")


def test_media_are_on_the_filesystem_unless_s3_is_asked_for(tmp_path):
    out = _settings_in_subprocess(
        {"ERRP_VAR_DIR": str(tmp_path)}, "s.MEDIA_STORAGE, s.STORAGES['default']"
    )
    assert out == ("filesystem", {"BACKEND": "django.core.files.storage.FileSystemStorage"})


def test_s3_media_storage_is_configured_from_the_environment(tmp_path):
    env = {
        "ERRP_VAR_DIR": str(tmp_path),
        "ERRP_MEDIA_STORAGE": "s3",
        "ERRP_S3_BUCKET": "lab-media",
        "ERRP_S3_ENDPOINT_URL": "http://127.0.0.1:9000",
        "ERRP_S3_REGION": "eu-west-1",
        "AWS_ACCESS_KEY_ID": "AKIDEXAMPLE",
        "AWS_SECRET_ACCESS_KEY": "not-in-the-settings",
    }
    storage = _settings_in_subprocess(env, "s.STORAGES['default']")
    assert storage == {
        "BACKEND": "storages.backends.s3.S3Storage",
        "OPTIONS": {
            "bucket_name": "lab-media",
            "location": "errp-lab",
            "default_acl": None,
            "querystring_auth": True,
            "file_overwrite": False,
            "endpoint_url": "http://127.0.0.1:9000",
            "region_name": "eu-west-1",
        },
    }
    assert "not-in-the-settings" not in repr(storage)  # boto3 reads the keys itself
    # the bucket may also come from django-storages' own variable; the prefix is configurable
    options = _settings_in_subprocess(
        {
            "ERRP_VAR_DIR": str(tmp_path),
            "ERRP_MEDIA_STORAGE": "S3",
            "AWS_STORAGE_BUCKET_NAME": "other",
            "ERRP_S3_PREFIX": "/lab-2/",
        },
        "s.STORAGES['default']['OPTIONS']",
    )
    assert options["bucket_name"] == "other" and options["location"] == "lab-2"
    assert "endpoint_url" not in options and "region_name" not in options


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ({"ERRP_MEDIA_STORAGE": "s3"}, "needs the bucket in ERRP_S3_BUCKET"),
        ({"ERRP_MEDIA_STORAGE": "ftp"}, "must be 'filesystem' or 's3', got 'ftp'"),
    ],
)
def test_bad_media_storage_settings_say_what_is_wrong(tmp_path, env, message):
    with pytest.raises(subprocess.CalledProcessError) as failure:
        _settings_in_subprocess({"ERRP_VAR_DIR": str(tmp_path), **env}, "s.STORAGES")
    assert "ImproperlyConfigured" in failure.value.stderr and message in failure.value.stderr


def test_a_missing_django_storages_is_a_system_check_error(tmp_path):
    import importlib.util

    env = {"ERRP_VAR_DIR": str(tmp_path), "ERRP_MEDIA_STORAGE": "s3", "ERRP_S3_BUCKET": "b"}
    env.update({k: v for k, v in os.environ.items() if not k.startswith(("DJANGO_", "ERRP_"))})
    env["PYTHONPATH"] = os.pathsep.join([str(PLATFORM_DIR), str(REPO_ROOT)])
    env.pop("DATABASE_URL", None)
    result = subprocess.run(
        [sys.executable, str(REPO_ROOT / "manage.py"), "check"],
        env=env,
        capture_output=True,
        text=True,
    )
    if importlib.util.find_spec("storages") is None:
        assert result.returncode != 0
        assert "errp.E001" in result.stderr and "pip install -e '.[s3]'" in result.stderr
    else:
        assert result.returncode == 0, result.stderr


def test_sqlite_transactions_take_the_write_lock_when_they_begin(tmp_path):
    options = _settings_in_subprocess(
        {"ERRP_VAR_DIR": str(tmp_path)}, "s.DATABASES['default']['OPTIONS']"
    )
    assert options == {
        "timeout": 20,
        "transaction_mode": "IMMEDIATE",
        "init_command": "PRAGMA journal_mode=WAL;",  # readers never wait for the writer
    }


def test_sqlite_journal_is_wal_unless_asked_and_a_bad_mode_is_refused(tmp_path):
    options = _settings_in_subprocess(
        {"ERRP_VAR_DIR": str(tmp_path), "ERRP_SQLITE_JOURNAL": "delete"},
        "s.DATABASES['default']['OPTIONS']['init_command']",
    )
    assert options == "PRAGMA journal_mode=DELETE;"
    with pytest.raises(subprocess.CalledProcessError) as refused:
        _settings_in_subprocess(
            {"ERRP_VAR_DIR": str(tmp_path), "ERRP_SQLITE_JOURNAL": "bogus"}, "s.DEBUG"
        )
    assert "ERRP_SQLITE_JOURNAL='BOGUS'" in refused.value.stderr


def test_web_processes_borrow_postgresql_connections_from_a_pool_the_gate_matches(tmp_path):
    url = "postgres://lab@127.0.0.1:5432/errp"
    web = _settings_in_subprocess(
        {"ERRP_VAR_DIR": str(tmp_path), "DATABASE_URL": url, "ERRP_WEB_NAME": "web-1",
         "ERRP_DB_POOL_SIZE": "6"},
        "s.DATABASES['default']['OPTIONS'].get('pool'), s.STUDIES_DB_CONCURRENCY",
    )  # fmt: skip
    assert web == ({"min_size": 1, "max_size": 6, "timeout": 10}, 6)
    worker = _settings_in_subprocess(
        {"ERRP_VAR_DIR": str(tmp_path), "DATABASE_URL": url},
        "'pool' in s.DATABASES['default'].get('OPTIONS', {})",
    )
    assert worker is False  # a Celery worker forks: no pool threads to lose

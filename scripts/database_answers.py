"""Exit 0 when the PostgreSQL at the URL given as argv[1] accepts a connection, 1 otherwise."""

import sys

import dj_database_url

if __name__ == "__main__":
    config = dj_database_url.parse(sys.argv[1])
    if "postgresql" not in config["ENGINE"]:
        sys.exit(1)
    try:
        import psycopg

        psycopg.connect(
            host=config["HOST"] or None,
            port=config["PORT"] or None,
            user=config["USER"] or None,
            password=config["PASSWORD"] or None,
            dbname=config["NAME"],
            connect_timeout=3,
        ).close()
    except Exception:  # noqa: BLE001 - any failure means "not available"
        sys.exit(1)
    sys.exit(0)

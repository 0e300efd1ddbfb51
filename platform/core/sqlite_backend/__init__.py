"""Django's SQLite backend with machine-wide writer turns (``base.DatabaseWrapper``)."""

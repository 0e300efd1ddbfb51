# ErrP Lab. Two commands: `make run` (set up + start the platform) and `make test` (set up +
# the whole test suite). Set-up is idempotent: a second run skips what is done.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PG_URL ?= postgres://127.0.0.1:5432/test

.PHONY: run test lint format bench reproduce lock clean system-run system-test help
.DEFAULT_GOAL := help

help:
	@echo "make run    set up and start the platform at http://127.0.0.1:8000 (Ctrl-C stops it)"
	@echo "make test   set up and run ruff + the whole test suite (SQLite, and PostgreSQL when one answers)"
	@echo "make bench  run the benchmarks under benchmarks/ (results in benchmarks/results/)"

# --- set-up -------------------------------------------------------------------------------
$(STAMP): pyproject.toml requirements.lock
	@test -x $(PY) || $$(scripts/find-python.sh) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet -c requirements.lock -e ".[dev]" --config-settings editable_mode=compat
	@touch $@

system-run:
	@scripts/ensure-system-packages.sh redis-server:redis-server

system-test:
	@scripts/ensure-system-packages.sh redis-server:redis-server chromium:chromium /usr/sbin/nginx:nginx openssl:openssl

# --- the two commands ---------------------------------------------------------------------
run: system-run $(STAMP)
	@$(VENV)/bin/errp serve

# The whole suite on SQLite in TEST_WORKERS processes (pytest-xdist; errp.testing gives each
# its own var folder, Redis, database, ports and processes, a module stays on one worker), and
# beside it, at the same time, the database-backed tests again on PostgreSQL when one answers
# (its report is printed after the first one's). Both print their 15 slowest tests.
TEST_WORKERS ?= 2
PG_TEST_WORKERS ?= 1

test: system-test $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	@pg="$${DATABASE_URL:-$(PG_URL)}"; pg_log=$$(mktemp -t errp-test-postgresql.XXXXXX); pg_pid=; \
	trap '[ -n "$$pg_pid" ] && kill $$pg_pid 2>/dev/null; rm -f "$$pg_log"' EXIT; \
	if $(PY) scripts/database_answers.py "$$pg"; then \
	  echo "== database-backed tests on PostgreSQL ($$pg) run beside the SQLite run; report below"; \
	  DATABASE_URL="$$pg" ERRP_TEST_PORT_BASE=26000 $(PY) -m pytest -n $(PG_TEST_WORKERS) --dist loadfile --durations=15 \
	    tests/platform > "$$pg_log" 2>&1 & pg_pid=$$!; \
	else echo "== no PostgreSQL answers at $$pg: database tests run on SQLite only"; fi; \
	env -u DATABASE_URL $(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile --durations=15; status=$$?; \
	if [ -n "$$pg_pid" ]; then \
	  wait $$pg_pid; pg_status=$$?; \
	  echo "== database-backed tests again on PostgreSQL ($$pg)"; cat "$$pg_log"; \
	  status=$$(( status || pg_status )); \
	fi; exit $$status

# --- the rest -----------------------------------------------------------------------------
lint: $(STAMP)
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff check --fix . && $(VENV)/bin/ruff format .

bench: $(STAMP)
	@for script in benchmarks/bench_*.py; do echo "== $$script"; $(PY) $$script || exit 1; done

lock: $(STAMP)
	$(PY) -m pip freeze --exclude-editable | sed 's/+cpu//' > requirements.lock.new
	@{ echo "# Full pin set resolved from pyproject.toml (pip freeze); used as pip constraints by the Makefile."; \
	   echo "# Regenerate with: make lock"; cat requirements.lock.new; } > requirements.lock && rm requirements.lock.new

clean:
	rm -rf $(VENV) var .pytest_cache .ruff_cache

# rodlaw: the two commands of the README's Quick start.
#   make run   - create/refresh .venv and run the main job
#   make test  - create/refresh .venv and run the whole test suite
#                (lint, the monorepo suite, each package alone in a clean venv)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
UV     := $(VENV)/bin/uv
PACKAGES := core lattice rod estimators viz study bench

.PHONY: run test env peers lint suite isolated bench clean

run: env
	$(VENV)/bin/rodlaw study
	@echo "report: $(CURDIR)/rodlaw-out/paper/report.md (open it first; metrics.json, charts, VTK files and renders beside it)"

test: env peers lint suite isolated

$(UV):
	bash scripts/bootstrap.sh "$(PYTHON)" "$(VENV)"

# Byte-compile at install time (uv does not by default, and with PYTHONDONTWRITEBYTECODE set
# every cold start would recompile numpy, scipy and scikit-learn: ~2 s of `rodlaw study`).
env: $(UV)
	$(UV) pip install --python $(PY) --quiet --compile-bytecode $(foreach p,$(PACKAGES),-e packages/$(p)) --group dev
	$(PY) -m compileall -qq -j 0 $(foreach p,$(PACKAGES),packages/$(p)/src)

peers: env
	bash scripts/install-peers.sh "$(VENV)"

lint: env
	$(VENV)/bin/ruff check .

suite: env
	$(PY) -m pytest

isolated: env
	$(PY) scripts/check_isolated.py $(PACKAGES)

# rodlaw bench (rodlaw-bench): every family with the peers, into bench-out/ (about 10 minutes
# on 2 cores); the renders and the cold start of rodlaw study have their own modules.
bench: env peers
	$(VENV)/bin/rodlaw bench all --out bench-out
	$(PY) -m rodlaw.bench.renders
	$(PY) -m rodlaw.bench.startup

clean:
	rm -rf $(VENV) .cache

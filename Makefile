# Every target creates .venv/ at the repo root and installs the project (editable, with test extras) first.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# the C core is built by the install (setup.py), so its sources are prerequisites of the stamp
CORE_SOURCES := $(wildcard cranebrake/core/*.c cranebrake/core/*.h)

.PHONY: run test test-fast test-long bench clean

$(STAMP): pyproject.toml setup.py $(CORE_SOURCES)
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(PY) build_fmu.py
	$(VENV)/bin/cranebrake cosim --plot build/cosim.png

test: $(STAMP)
	$(PY) -m pytest -q

# the library's unit tests only (tests/unit/: no FMU is built)
test-fast: $(STAMP)
	$(PY) -m pytest -q tests/unit

# the long property run, one shard per core (SHARDS=n to choose), then the shards' records summed;
# the first shard also runs tests/system/test_chost.py's long tests (1000 C-host runs, valgrind: build/chost-long.json);
# the records go to build/ (CRANEBRAKE_RECORDS; a plain pytest run keeps them in a temporary folder)
SHARDS ?= $(shell nproc)
test-long: $(STAMP)
	mkdir -p build; rm -f build/property-stats/long-*.json
	pids=""; for k in $$(seq 0 $$(($(SHARDS) - 1))); do \
	  CRANEBRAKE_RECORDS=$(CURDIR)/build CRANEBRAKE_PROPERTY_SHARD=$$k/$(SHARDS) $(PY) -m pytest -q -p no:cacheprovider -m long \
	    > build/test-long.shard$$k.log 2>&1 & pids="$$pids $$!"; done; \
	rc=0; for p in $$pids; do wait $$p || rc=1; done; \
	tail -n 3 build/test-long.shard*.log; $(PY) tests/property_stats.py; exit $$rc

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf build $(VENV)

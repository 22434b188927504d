# grnfactory developer entry points. `make demo` and `make test` set themselves up on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEMO   ?= out/demo

.PHONY: install demo test bench clean

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	$(PY) -m grnfactory.robots.warmup  # compile the numba collision kernels into their disk cache
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(PY) -m grnfactory generate --recipe demo --out $(DEMO) --workers 2
	$(PY) -m grnfactory validate $(DEMO)
	$(PY) -m grnfactory show $(DEMO) --scene scene_0 --split train --out $(DEMO)/scene_0.png
	$(PY) -m grnfactory annotate $(DEMO) --robot panda --workers 2 --summary
	$(PY) -m grnfactory verify $(DEMO) --robot panda --sample 8 --quiet
	$(PY) -m grnfactory stats $(DEMO) --robot panda --plots $(DEMO)/stats
	@echo "demo outputs: scenes $(DEMO)/scenes/, manifest $(DEMO)/manifest.json, picture $(DEMO)/scene_0.png,"
	@echo "              labels $(DEMO)/labels/panda/, label plots $(DEMO)/stats/"

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) bench/generate.py
	$(PY) bench/geometry.py
	$(PY) bench/annotate.py
	$(PY) bench/inference.py

clean:
	rm -rf out .pytest_cache

# grnfactory developer entry points. `make demo` and `make test` set themselves up on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEMO   ?= out/demo

.PHONY: install browser demo test bench schemas clean

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	$(PY) -m grnfactory.robots.warmup  # compile the numba collision and IK kernels into their disk cache
	@touch $(STAMP)

install: $(STAMP)

# Headless Chromium (the OS package) for the viewer tests: installed with apt-get when missing (as
# root, or through password-less sudo); without apt-get those tests skip and say why.
browser:
	@if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then :; \
	elif command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  echo "installing chromium (apt-get) for the viewer tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	elif command -v apt-get >/dev/null 2>&1 && sudo -n true 2>/dev/null; then \
	  echo "installing chromium (sudo apt-get) for the viewer tests"; \
	  sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	else echo "make: no chromium and no apt-get as root: the headless-browser viewer tests will be skipped"; fi

demo: $(STAMP)
	$(PY) -m grnfactory generate --recipe demo --out $(DEMO) --workers 2
	$(PY) -m grnfactory validate $(DEMO)
	$(PY) -m grnfactory show $(DEMO) --scene scene_0 --split train --out $(DEMO)/scene_0.png
	$(PY) -m grnfactory annotate $(DEMO) --robot panda --workers 2 --summary
	$(PY) -m grnfactory verify $(DEMO) --robot panda --sample 8 --quiet
	$(PY) -m grnfactory stats $(DEMO) --robot panda --plots $(DEMO)/stats
	@echo "demo outputs: scenes $(DEMO)/scenes/, manifest $(DEMO)/_manifest.json, picture $(DEMO)/scene_0.png,"
	@echo "              labels $(DEMO)/labels/panda/, label plots $(DEMO)/stats/"

test: $(STAMP) browser
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) bench/generate.py
	$(PY) bench/geometry.py
	$(PY) bench/annotate.py
	$(PY) bench/inference.py
	$(PY) bench/view.py

schemas: $(STAMP)
	$(PY) -m grnfactory.recipe_schema --write

clean:
	rm -rf out .pytest_cache

# The two commands of the README. Each creates .venv when missing and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs
# The Cortex-M7 cross tools and emulator of the C export's tests (docs/embedded.md), installed
# once from Debian when missing; the stamp is per checkout (override: make CROSS_STAMP=...).
CROSS_STAMP ?= $(VENV)/.cross-tools
CROSS_PACKAGES := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm

.PHONY: demo test bench docs clean cross-tools

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[all,test]"
	touch $(STAMP)

# numba's on-disk cache, filled once after the install (and again when a kernel's source
# or the warm-up itself changes): the first demo, test or command then loads machine code
# instead of compiling it.
WARM_STAMP := $(VENV)/.numba-warm
KERNEL_SOURCES := $(wildcard src/refgov/core/_*kernels.py src/refgov/core/governors/_*kernel*.py \
                  src/refgov/flight/_compiled_*.py) src/refgov/jobs/warm.py

$(WARM_STAMP): $(STAMP) $(KERNEL_SOURCES)
	MPLBACKEND=Agg $(BIN)/python -m refgov.jobs.warm
	touch $(WARM_STAMP)

# Sphinx and numpydoc, for make docs only (make test does not need them).
$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[docs]"
	touch $(DOCS_STAMP)

# Present already: stamp. Else apt-get as root: install, stamp. Else one line, no stamp (the
# emulator tests then skip with that reason, and fail instead when CI=true).
$(CROSS_STAMP):
	@if command -v arm-none-eabi-gcc >/dev/null 2>&1 && command -v qemu-system-arm >/dev/null 2>&1 \
	    && [ -d /usr/lib/arm-none-eabi/newlib ]; then \
	  mkdir -p $(dir $@) && touch $@; \
	elif ! command -v apt-get >/dev/null 2>&1 || [ "$$(id -u)" != 0 ]; then \
	  echo "refgov: no apt-get or not root: $(CROSS_PACKAGES) not installed, the Cortex-M7 tests will skip"; \
	elif { apt-get install -y -qq --no-install-recommends $(CROSS_PACKAGES) >/dev/null 2>&1 \
	       || { apt-get update -qq >/dev/null 2>&1 \
	            && apt-get install -y -qq --no-install-recommends $(CROSS_PACKAGES) >/dev/null 2>&1; }; }; then \
	  mkdir -p $(dir $@) && touch $@; \
	else \
	  echo "refgov: apt-get could not install $(CROSS_PACKAGES), the Cortex-M7 tests will skip"; \
	fi

cross-tools: $(CROSS_STAMP)

demo: $(WARM_STAMP)
	MPLBACKEND=Agg $(BIN)/refgov demo

test: $(WARM_STAMP) $(CROSS_STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -n 2 --dist worksteal

bench: $(WARM_STAMP) $(CROSS_STAMP)
	MPLBACKEND=Agg $(BIN)/python benchmarks/run.py

# The API reference and tutorials, HTML in docs/_build/html; a warning fails the build, and the
# tutorials run their example scripts (docs/_ext/runscript.py).
docs: $(DOCS_STAMP)
	rm -rf docs/generated
	MPLBACKEND=Agg $(BIN)/sphinx-build -b html -W --keep-going docs docs/_build/html

clean:
	rm -rf $(VENV) results .pytest_cache docs/_build docs/generated

PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup demo test lint clean pretrained browser

$(STAMP): pyproject.toml
	@command -v $(PY) >/dev/null 2>&1 || { echo "need Python 3.11 ($(PY)) on PATH"; exit 2; }
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch pinned: 2.13.0 is the CPU build that lies on this disk; a looser pin pulls a CUDA build
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

lint: setup
	$(BIN)/ruff check src tests bench

# headless Chromium for the HTML report's browser test (Debian's package; skipped where it cannot be had)
browser:
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } ; } || \
	  echo "no chromium: the browser test will be skipped (install Debian's chromium package to run it)"

test: setup lint browser
	$(BIN)/pytest

demo: setup
	bash scripts/demo.sh

# the shipped `pretrained` skill from nothing (about 3 hours on 2 cores; resumable: rerun to continue)
pretrained: setup
	bash scripts/pretrained.sh

clean:
	rm -rf $(VENV) demo-out

# Two commands do all the set-up on a fresh Linux machine with Python 3:
#   make demo   renders hello.mp4 from text (no display or sound card needed)
#   make test   runs the test suite
VENV ?= .venv
PYTHON ?= python3
STAMP := $(VENV)/.installed-$(shell cksum < pyproject.toml | cut -d' ' -f1)
TEXT ?= Hello! [joy] Nice to meet you. [surprise 70%] Would you like to hear a story?

.PHONY: demo test system-deps lint clean

$(STAMP): pyproject.toml
	@bash tools/system_deps.sh
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -q --upgrade pip
	$(VENV)/bin/python -m pip install -q -e '.[dev]'
	@rm -f $(VENV)/.installed-* && touch $@

demo: $(STAMP)
	$(VENV)/bin/mimika render "$(TEXT)" -o hello.mp4

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

system-deps:
	@bash tools/system_deps.sh

lint: $(STAMP)
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check . && $(VENV)/bin/mypy

clean:
	rm -rf $(VENV) build *.egg-info hello.mp4

# zmpgait: set-up, tests and the main job. Every target installs what it needs.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= runs/default

.PHONY: install system-deps evolve walk test test-slow lint bench clean

# Editable install with the test extras; reruns only when pyproject.toml changes.
install: $(STAMP)
$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory system-deps
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# Offscreen-rendering libraries (EGL and OSMesa) for videos; needs root and apt.
# Without them everything but --video works, and --video says what is missing.
system-deps:
	@if ldconfig -p 2>/dev/null | grep -q libEGL.so.1 && ldconfig -p | grep -q libOSMesa; then \
	  :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing offscreen GL libraries (apt-get)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 libosmesa6 >/dev/null; \
	else \
	  echo "note: offscreen GL libraries missing (libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 or libosmesa6); videos need them"; \
	fi

# Main job. Until the evolution lands: a walk of the default gait, with its
# metrics, plots and video in $(OUT).
evolve: install
	$(BIN)/zmpgait walk --out $(OUT) --video $(OUT)/walk.mp4

walk: install
	$(BIN)/zmpgait walk

test: install
	$(BIN)/ruff check src tests
	$(BIN)/python -m pytest -q

test-slow: install
	$(BIN)/python -m pytest -q -m slow

lint: install
	$(BIN)/ruff check src tests

bench: install
	$(BIN)/zmpgait bench

clean:
	rm -rf $(VENV) runs build src/*.egg-info .pytest_cache .ruff_cache

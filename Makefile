# zmpgait: set-up, tests and the main job. Every target installs what it needs.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= runs/default

.PHONY: install system-deps evolve evolve-paper paper walk test test-fast test-slow lint bench numbers figures docs clean

# Editable install with the test extras, at the versions in constraints.txt (those
# the documented numbers were measured with); reruns when either file changes.
install: $(STAMP)
$(STAMP): pyproject.toml constraints.txt setup.py src/zmpgait/envs/_gymnasium_hook.py
	@$(MAKE) --no-print-directory system-deps
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[test]"
	touch $(STAMP)

# Offscreen-rendering libraries (EGL and OSMesa) for videos; needs root and apt.
# Without them everything but --video works, and --video says what is missing.
system-deps:
	@if ldconfig -p 2>/dev/null | grep -q libEGL.so.1 && ldconfig -p | grep -q libOSMesa; then \
	  :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing offscreen GL libraries (apt-get)"; \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 libosmesa6 >/dev/null; } \
	  || echo "note: apt-get could not install the GL libraries; videos will say what is missing"; \
	else \
	  echo "note: offscreen GL libraries missing (libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 or libosmesa6); videos need them"; \
	fi

# Main job: the default gait evolution (ZMP genome, population 24, 25
# generations, about half a minute on 2 cores), its learning curve and a video
# of the best gait, in $(OUT). Starts over in $(OUT) each time.
evolve: install
	$(BIN)/zmpgait evolve --out $(OUT) --force --video $(OUT)/best.mp4

# Paper-scale evolution (population 30, 50 generations; a few minutes).
evolve-paper: install
	$(BIN)/zmpgait evolve --population 30 --generations 50 --out runs/paper-zmp --force \
	  --video runs/paper-zmp/best.mp4

# Every experiment of the paper at this project's paper scale, then the report
# with the verdicts (runs/paper/report/report.html); $(PAPER)/paper.json holds
# each step's wall time (docs/results.md: 22 min 29 s on 2 cores).
PAPER := runs/paper
paper: install
	$(BIN)/zmpgait paper --out $(PAPER)

walk: install
	$(BIN)/zmpgait walk

# The test files run on $(WORKERS) workers (pytest-xdist), a file to a worker.
WORKERS ?= 2
test: install
	$(BIN)/ruff check src tests
	$(BIN)/python -m pytest -q -n $(WORKERS) --dist loadfile

# The developer loop: everything but the end-to-end runs (make test runs them too).
test-fast: install
	$(BIN)/ruff check src tests
	$(BIN)/python -m pytest -q -n $(WORKERS) --dist loadfile -m "not slow and not e2e"

test-slow: install
	$(BIN)/python -m pytest -q -m slow

lint: install
	$(BIN)/ruff check src tests

# docs/numbers.json, the numbers the README quotes, from make evolve's and make paper's runs.
numbers: install
	$(BIN)/python docs/numbers.py

# The figures of the README and docs from the runs that make them (make evolve, make paper,
# calibrate) and the cheap ones drawn afresh.
figures: install
	$(BIN)/zmpgait walk --out runs/walk
	mkdir -p runs/plan && $(BIN)/zmpgait plan --plot runs/plan/plan-zmp-trot.png
	$(BIN)/python docs/numbers.py --figures

bench: install
	$(BIN)/zmpgait bench
	$(BIN)/zmpgait bench --evolve

# The documentation site (mkdocs.yml): the pages of docs/ and the API reference
# rendered from the docstrings, into site/ (open site/index.html).
docs: install
	$(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) runs build site src/*.egg-info .pytest_cache .ruff_cache

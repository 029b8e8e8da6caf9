# The README's two commands: `make demo` and `make test`. Every target sets itself up.
PY      := .venv/bin/python
STAMP   := .venv/.installed
export SDL_VIDEODRIVER ?= dummy
export MPLBACKEND ?= Agg

.PHONY: venv test test-slow test-libraries lint demo bench docs clean

venv: $(STAMP)

# torch first, pinned to the CPU build that lies on this machine's disk; the package's
# range (torch>=2.2,<3) is then already satisfied and pip pulls nothing larger.
$(STAMP): pyproject.toml
	python3 -m venv .venv
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[all]"
	touch $(STAMP)

# the kernels of every id compiled first on every core (numba compiles on one; a fresh clone's
# suite otherwise compiles them test by test), then the tests on every core (pytest-xdist),
# loading them from the cache
test: $(STAMP)
	-$(PY) -m mech_envs.warm --quiet  # a speed-up only: the tests report what fails
	$(PY) -m pytest -m "not slow" -q -n auto

# The checks marked slow, but for the ones with their own targets: the other RL libraries'
# (make test-libraries) and the browser's (tests/test_docs_site.py after make docs).  .ci/run runs
# all three.  pytest exits 5 when nothing is selected: that is not a failure.
test-slow: $(STAMP)
	$(PY) -m pytest -m slow -q -n auto --ignore-glob='tests/test_lib_*.py' --ignore=tests/test_docs_site.py; status=$$?; if [ $$status -eq 5 ]; then echo "no checks are marked slow"; else exit $$status; fi

# Other RL libraries' front doors (docs/libraries.md), slow ones included: TorchRL, skrl, Tianshou
# and sbx (JAX) in .venv; Ray RLlib, which pins gymnasium==1.2.2, in .venv-rllib.  The imports first:
# a library that failed to install must fail here, not skip its tests.
LIBS_STAMP  := .venv/.libraries-installed
RLLIB_PY    := .venv-rllib/bin/python
RLLIB_STAMP := .venv-rllib/.installed
$(LIBS_STAMP): $(STAMP) pyproject.toml
	echo "torch==2.13.0" > .venv/constraints.txt
	$(PY) -m pip install --quiet -c .venv/constraints.txt -e ".[libraries]"
	touch $(LIBS_STAMP)

$(RLLIB_STAMP): pyproject.toml
	python3 -m venv .venv-rllib
	$(RLLIB_PY) -m pip install --quiet --upgrade pip
	$(RLLIB_PY) -m pip install --quiet torch==2.13.0
	echo "torch==2.13.0" > .venv-rllib/constraints.txt
	$(RLLIB_PY) -m pip install --quiet -c .venv-rllib/constraints.txt -e ".[rllib,fast]" "pytest>=8.2"
	touch $(RLLIB_STAMP)

test-libraries: $(LIBS_STAMP) $(RLLIB_STAMP)
	$(PY) -c "import torchrl, skrl, tianshou, sbx, jax"
	$(PY) -m pytest -q tests/test_lib_torchrl.py tests/test_lib_skrl.py tests/test_lib_tianshou.py tests/test_lib_sbx.py
	$(RLLIB_PY) -c "import ray.rllib"
	$(RLLIB_PY) -m pytest -q tests/test_lib_rllib.py

lint: $(STAMP)  # ruff: the rules and line length in pyproject.toml
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

demo: $(STAMP)
	$(PY) -m training.demo --out runs/demo

bench: $(STAMP)  # the soak: 10^8 steps per id (a few minutes), exit 1 if the memory grows
	$(PY) benchmarks/throughput.py
	$(PY) benchmarks/thread_scaling.py
	$(PY) benchmarks/variation.py
	$(PY) benchmarks/first_use.py
	$(PY) benchmarks/soak.py

# The site, into docs/_build/html/: Sphinx + MyST + Furo, warnings as errors.  docs/generate.py
# writes the env pages, the API reference and the figures (cached in docs/_figures/: made again
# only when the package changed).  tests/test_docs_site.py opens it in headless chromium.
DOCS_STAMP := .venv/.docs-installed
$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install --quiet -e ".[docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(PY) -m sphinx -W --keep-going -q -b html docs docs/_build/html
	@echo "docs/_build/html/index.html"

clean:  # also numba's kernel caches (they do not notice a change of mech_envs/fast.py's options)
	rm -rf .venv .venv-rllib runs .pytest_cache docs/_build docs/_figures
	find mech_envs -name '*.nb[ic]' -delete

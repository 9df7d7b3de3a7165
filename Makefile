# Two commands do everything on a fresh machine: `make demo` and `make test` (see README.md).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed
DEMO_STORAGE ?= prefvec_results

.PHONY: install test test-fast demo clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# constraints.txt pins every package (torch to the CPU build); OmniSafe goes in with --no-deps
# because its own pins do not install on Python 3.11 (docs/design.md, "Other libraries' pitfalls").
$(INSTALLED): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/pip install --disable-pip-version-check -c constraints.txt -e ".[dev,omnisafe]"
	$(BIN)/pip install --disable-pip-version-check -c constraints.txt --no-deps omnisafe==0.5.0
	touch $(INSTALLED)

install: $(INSTALLED)

test: install
	$(BIN)/python -m pytest

test-fast: install
	$(BIN)/python -m pytest -m "not integration"

DEMO_ALGOS := prefvec_d,prefvec_s,fastrl,prefvec_d_per,dqn,ppo,sac,cpo,p3o

# Every algorithm on GridWorld, one seed, a short budget, then the table and plots.
demo: install
	$(BIN)/prefvec compare --env gridworld --algos $(DEMO_ALGOS) --seeds 1 --episodes 600 \
		--eval-interval 200 --eval-episodes 20 --storage $(DEMO_STORAGE)/demo
	$(BIN)/prefvec report $$(ls -d $(DEMO_STORAGE)/demo/compare_gridworld_* | tail -n 1)

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache

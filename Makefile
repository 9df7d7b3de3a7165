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
# uv installs exactly what pip would from the same pins, in seconds instead of minutes. It reads
# no pip configuration, so PIP_FIND_LINKS (where a local torch wheel may lie) is passed on; where
# uv still cannot install (an index only pip is configured for), pip does it. --compile-bytecode
# as pip does: under PYTHONDONTWRITEBYTECODE every Ray worker would otherwise compile Ray anew.
UV := $(BIN)/uv pip install --python $(BIN)/python --compile-bytecode $(foreach links,$(PIP_FIND_LINKS),--find-links $(links)) -c constraints.txt
$(INSTALLED): $(BIN)/python pyproject.toml constraints.txt
	($(BIN)/pip install --disable-pip-version-check -q uv==0.9.30 && $(UV) -e ".[dev,omnisafe]") || \
		$(BIN)/pip install --disable-pip-version-check -c constraints.txt -e ".[dev,omnisafe]"
	$(BIN)/pip install --disable-pip-version-check -q -c constraints.txt --no-deps omnisafe==0.5.0
	touch $(INSTALLED)

install: $(INSTALLED)

# Two pytest-xdist workers (tests/conftest.py): the integration tests that use both CPUs run one
# after another on one, the single-core ones one after another on the other, the unit tests spread
# over both. The slowest tests are listed at the end.
test: install
	$(BIN)/python -m pytest -n 2 --dist loadgroup --durations=15

test-fast: install
	$(BIN)/python -m pytest -m "not integration"

# PrefVeC_D, DQN and PPO on GridWorld, one seed: the first 1,500 episodes of the paper's 20,000,
# then the table and plots. DQN and PPO keep the paper's settings; PrefVeC_D gets the settings
# under which it learns within 1,500 episodes (README, "Two commands"): the averaged Huber loss
# with plain Adam and no gradient clamp, 40 updates per episode, learning from 256 transitions.
DEMO_SETTINGS := --set td_loss=huber --set loss_reduction=mean --set grad_clip=null --set adam_amsgrad=false \
	--set updates_per_episode=40 --set num_steps_sampled_before_learning_starts=256

demo: install
	$(BIN)/prefvec compare --env gridworld --algos prefvec_d,dqn,ppo --seeds 1 --episodes 20000 --stop-at 1500 \
		--eval-interval 250 --eval-episodes 50 $(DEMO_SETTINGS) --storage $(DEMO_STORAGE)/demo
	$(BIN)/prefvec report $$(ls -d $(DEMO_STORAGE)/demo/compare_gridworld_* | tail -n 1)

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache

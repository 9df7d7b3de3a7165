"""Test-run settings shared by every module."""

import os

import pytest


def pytest_configure(config):
    # Two pytest-xdist workers and the Ray workers they start share the cores: one math-library
    # thread each, set before torch is first imported (torch reads it once). The networks here are
    # small, so a second thread only waits for the first.
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def pytest_collection_modifyitems(items):
    # `make test` runs two pytest-xdist workers with --dist loadgroup. The integration tests that
    # use both CPUs (two Ray trials, a remote env runner, stock and fast highway-env side by side)
    # run one after another on one worker: two of them at once would each get half the CPUs they
    # were written for. The single-core ones (training in the test's own process, an OmniSafe
    # worker) run one after another on the other worker, beside them and the unit tests.
    for item in items:
        if item.get_closest_marker("integration") is not None:
            single_core = item.get_closest_marker("single_core") is not None
            item.add_marker(pytest.mark.xdist_group("integration_single_core" if single_core else "integration"))


@pytest.fixture(scope="session")
def two_cpu_ray(tmp_path_factory):
    """One 2-CPU local Ray for every integration test that trains in this process.

    Started once: a Ray start and stop cost seconds each. Its workers (and this process) build the
    SUMO network into a temporary cache, never into the user's home folder.
    """
    import ray

    previous = os.environ.get("PREFVEC_SUMO_CACHE")
    os.environ["PREFVEC_SUMO_CACHE"] = str(tmp_path_factory.mktemp("sumo_cache"))  # Ray's workers inherit it
    # "local": a Ray of this process's own, even while the other pytest-xdist worker runs one.
    ray.init(address="local", num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()
    if previous is None:
        os.environ.pop("PREFVEC_SUMO_CACHE")
    else:
        os.environ["PREFVEC_SUMO_CACHE"] = previous

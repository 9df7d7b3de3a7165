"""Test-run settings shared by every module."""

import pytest


# Integration tests that start no Ray: stock and fast highway-env side by side, OmniSafe's own
# worker processes. They run with the unit tests.
WITHOUT_RAY = ("tests/test_highway_speedups.py", "tests/test_omnisafe_baselines.py", "tests/test_omnisafe_categorical.py")


def pytest_collection_modifyitems(items):
    # `make test` runs two pytest-xdist workers with --dist loadgroup: the integration tests that
    # use Ray, each on both CPUs, stay together on one worker, one after another, while the other
    # worker runs the unit tests and the integration tests without Ray beside them. Two Ray tests
    # at once would each get half the CPUs they were written for.
    for item in items:
        if item.get_closest_marker("integration") is not None:
            without_ray = item.nodeid.startswith(WITHOUT_RAY)
            item.add_marker(pytest.mark.xdist_group("integration_without_ray" if without_ray else "integration"))


@pytest.fixture(scope="session")
def two_cpu_ray(tmp_path_factory):
    """One 2-CPU local Ray for every integration test that trains in this process.

    Started once: a Ray start and stop cost seconds each. Its workers (and this process) build the
    SUMO network into a temporary cache, never into the user's home folder.
    """
    import os

    import ray

    previous = os.environ.get("PREFVEC_SUMO_CACHE")
    os.environ["PREFVEC_SUMO_CACHE"] = str(tmp_path_factory.mktemp("sumo_cache"))  # Ray's workers inherit it
    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()
    if previous is None:
        os.environ.pop("PREFVEC_SUMO_CACHE")
    else:
        os.environ["PREFVEC_SUMO_CACHE"] = previous

"""Test-run settings shared by every module."""

import pytest


def pytest_collection_modifyitems(items):
    # `make test` runs two pytest-xdist workers with --dist loadgroup: the integration tests, each
    # of which starts Ray on both CPUs, stay together on one worker, one after another, while the
    # other worker runs the unit tests beside them. Two integration tests at once would each get
    # half the CPUs they were written for.
    for item in items:
        if item.get_closest_marker("integration") is not None:
            item.add_marker(pytest.mark.xdist_group("integration"))

"""The public imports README and docs/design.md promise survive the package layout."""

import subprocess
import sys


def test_the_documented_imports_resolve_to_the_moved_modules():
    from rllib_prefvec import PrefVeC, PrefVeCConfig, evaluate
    from rllib_prefvec.algorithm.prefvec import PrefVeC as moved_algorithm
    from rllib_prefvec.curriculum import next_preference_published
    from rllib_prefvec.curriculum.rules import next_preference_published as moved_rule
    from rllib_prefvec.gpi import gpi_actions  # noqa: F401
    from rllib_prefvec.harness import run_training, tuned_example_main
    from rllib_prefvec.harness.library_evaluation import evaluate as moved_evaluate
    from rllib_prefvec.harness.training import run_training as moved_run_training

    assert PrefVeC is moved_algorithm and PrefVeCConfig().algo_class is moved_algorithm
    assert next_preference_published is moved_rule
    assert evaluate is moved_evaluate and run_training is moved_run_training
    assert callable(tuned_example_main)


def test_the_cli_and_the_maths_import_without_ray():
    probe = (
        "import sys, rllib_prefvec, rllib_prefvec.curriculum, rllib_prefvec.gpi, rllib_prefvec.harness, "
        "rllib_prefvec.harness.cli, rllib_prefvec.harness.results; sys.exit('ray' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", probe]).returncode == 0

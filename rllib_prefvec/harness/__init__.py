"""Everything around the algorithm: the CLI, one training run, comparisons, reports, evaluation.

``training`` (one Tune run), ``compare`` (a sweep), ``report`` and ``results`` (tables and plots),
``library_evaluation`` and ``video`` (``prefvec evaluate``), ``registry`` (the CLI's env and
algorithm names), ``cluster`` (Ray start-up), ``metrics_callback`` (the shared result keys).
"""

__all__ = ["ProgressPrinter", "TrialSettings", "build_algorithm_config", "run_training", "tuned_example_main"]


def __getattr__(name: str):
    # `training` imports Ray; load it on first use so that the CLI can check its arguments, and
    # `results`/`report` can be read, without importing Ray.
    if name in __all__:
        from rllib_prefvec.harness import training

        return getattr(training, name)
    raise AttributeError(f"module 'rllib_prefvec.harness' has no attribute {name!r}")

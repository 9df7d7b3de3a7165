"""PrefVeC as an RLlib algorithm, in RLlib's own layout (``rllib/algorithms/dqn/``).

``prefvec``: the config and ``training_step`` (``config_checks``: its validation;
``curriculum_states``: the states a task switch hands the dynamic rule);
``successor_features_module``: the RLModule;
``prefvec_learner`` and ``prefvec_loss``: the learner and its loss; ``columnar_replay_buffer``:
the prioritized replay's fast sampler; ``variants``: the paper's PrefVeC_D, PrefVeC_S and FastRL.
"""

from rllib_prefvec.algorithm.prefvec import PrefVeC, PrefVeCConfig

__all__ = ["PrefVeC", "PrefVeCConfig"]

"""Keys shared by the PrefVeC module, learner, algorithm and callbacks."""

# Batch column: reward features phi of each transition (from the step out of s_t).
PHI = "phi"

# Forward-pass outputs of SuccessorFeaturesTorchModule.
PSI = "psi"  # online psi of the active head at s, (B, A, d)
PSI_TARGET_NEXT = "psi_target_next"  # target psi of the active head at s', (B, A, d)
QF_PREDS = "qf_preds"  # psi_active(s) . w_active, (B, A) (RLlib's QNetAPI key)

# Learner metrics.
SF_LOSS_KEY = "sf_loss"
PRIORITY_MEAN_KEY = "priority_mean"

# Result keys (Tune flattens them to curriculum/task, curriculum/w, ...).
CURRICULUM = "curriculum"
CURRICULUM_TASK = "task"
CURRICULUM_W = "w"
CURRICULUM_CHANGED_FRACTION = "changed_fraction"

CURRICULUM_MODES = ("dynamic", "static", "none")

# The other settings' allowed values (PrefVeCConfig.curriculum / .training).
AFTER_TARGET = ("repeat", "stop")
STATE_SAMPLING = ("prioritized", "uniform")
IS_WEIGHT_NORMALIZATIONS = ("batch_max", "buffer_min")

# Result key of the sampled training batches' composition: replay/<feature>_fraction.
REPLAY = "replay"

# Why PrefVeC trains on one learner (PrefVeCConfig.validate and the CLI say it before Ray starts).
ONE_LEARNER_ONLY = (
    "PrefVeC trains on one learner (num_learners 0 or 1): with several, RLlib's DDP would average "
    "the summed SF loss's gradients over the batch shards (halving them before the [-1, 1] clamp) "
    "and each learner would return wPER priorities for its shard only; more env runners are what "
    "speeds a trial up (docs/cluster.md)"
)

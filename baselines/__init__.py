"""Baseline algorithms for the comparison: RLlib's own algorithms and the OmniSafe adapter."""

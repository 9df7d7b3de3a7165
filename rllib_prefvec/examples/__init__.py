"""Example envs that keep the env contract (docs/own-env.md)."""

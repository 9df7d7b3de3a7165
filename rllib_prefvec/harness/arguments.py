"""Checks of ``prefvec``'s command-line input, all made before Ray starts.

Each raises ValueError (or argparse's ArgumentTypeError) with the one line the CLI prints.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Sequence

from rllib_prefvec.constants import ONE_LEARNER_ONLY
from rllib_prefvec.harness.registry import get_algorithm, get_env, is_prefvec


def _int_at_least(text: str, minimum: int, expected: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {value}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int_at_least(text, 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _int_at_least(text, 0, "an integer >= 0")


def check_storage(storage: str) -> None:
    """Create the ``--storage`` folder now, so a path that cannot be used fails before Ray starts.

    URIs (``s3://...``) are left to Tune's pyarrow file systems.
    """
    if "://" in storage:
        return
    path = Path(storage).expanduser()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--storage {storage}: cannot create this folder ({error.strerror or error})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"--storage {storage}: this folder is not writable")


def parse_settings(pairs: Sequence[str], flag: str) -> dict:
    """``["a=1", "b=x"]`` -> ``{"a": 1, "b": "x"}``: JSON values, bare words as strings."""
    settings = {}
    for pair in pairs:
        name, equals, value = pair.partition("=")
        if not name or not equals:
            raise ValueError(f"{flag} expects NAME=VALUE; got {pair!r}")
        try:
            settings[name] = json.loads(value)
        except json.JSONDecodeError:
            settings[name] = value
    return settings


def parse_nested_settings(pairs: Sequence[str], flag: str) -> dict:
    """``["algo_cfgs.update_iters=2"]`` -> ``{"algo_cfgs": {"update_iters": 2}}``: dotted names nest."""
    nested: dict = {}
    for name, value in parse_settings(pairs, flag).items():
        *parents, leaf = name.split(".")
        if not all(parents) or not leaf:
            raise ValueError(f"{flag} expects NAME=VALUE with a dotted NAME such as algo_cfgs.update_iters; got {name!r}")
        node = nested
        for parent in parents:
            node = node.setdefault(parent, {})
            if not isinstance(node, dict):
                raise ValueError(f"{flag} sets {parent!r} both as a value and as a group")
        node[leaf] = value
    return nested


def check_omnisafe_settings(args: argparse.Namespace, algos: Sequence[str]) -> dict:
    """``--omnisafe-set``'s nested settings, checked against each OmniSafe algorithm's own config."""
    settings = parse_nested_settings(args.omnisafe_set, "--omnisafe-set")
    if not settings:
        return settings
    omnisafe_algos = [algo for algo in algos if get_algorithm(algo).kind == "omnisafe"]
    if not omnisafe_algos:
        raise ValueError("--omnisafe-set applies to OmniSafe's algorithms (cpo, p3o), and --algos has none")
    from baselines.omnisafe_runner import make_run_spec

    for algo in omnisafe_algos:
        try:
            make_run_spec(algo, args.env, args.episodes, 0, os.devnull, custom_cfgs=settings, preset=args.baselines)
        except KeyError as error:  # a KeyError's text is its repr: unquote it
            raise ValueError(f"--omnisafe-set: {error.args[0]}") from None
        except ValueError as error:
            raise ValueError(f"--omnisafe-set: {error}") from None
    return settings


def check_env_settings(args: argparse.Namespace) -> dict:
    """``--env-set``'s options, checked by building the env once with them (gymnasium loads only if given)."""
    options = parse_settings(args.env_set, "--env-set")
    if not options:
        return options
    from rllib_prefvec.envs.user_envs import check_env_options

    return check_env_options(get_env(args.env).gym_id, options)


def check_num_learners(algos: Sequence[str], num_learners: int) -> None:
    """PrefVeC's variants train on one learner: refuse more before Ray starts."""
    prefvec = [algo for algo in algos if is_prefvec(algo)]
    if num_learners > 1 and prefvec:
        raise ValueError(f"--num-learners {num_learners} with {', '.join(prefvec)}: {ONE_LEARNER_ONLY}")

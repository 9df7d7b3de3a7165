"""The ``prefvec`` command line.

``prefvec train --env gridworld --algo dqn --episodes 2000`` runs one Tune experiment;
``prefvec compare --env gridworld --algos prefvec_d,dqn --seeds 3 --episodes 3000`` runs several
algorithms x seeds as one; ``prefvec report`` tabulates and plots a comparison, ``prefvec archive``
keeps the little of it a report needs, and ``prefvec evaluate CHECKPOINT --w -1000,1`` runs a
trained PrefVeC library under any preference. Arguments
are checked against the registries before Ray is imported, so a typo costs milliseconds.
Exit codes: 0 done, 1 the trial failed, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from rllib_prefvec.harness.arguments import (check_env_settings, check_num_learners, check_omnisafe_settings,
                                             check_storage, non_negative_int, parse_settings, positive_int)
from rllib_prefvec.harness.cluster import check_cluster_address, check_num_cpus
from rllib_prefvec.envs.time_limit import TIME_LIMIT_MODES
from rllib_prefvec.harness.registry import ALGORITHMS, BASELINE_PRESETS, ENVS, get_algorithm, get_env

EXIT_OK, EXIT_TRIAL_FAILED, EXIT_BAD_INPUT = 0, 1, 2
DEFAULT_STORAGE = "prefvec_results"


def _add_trial_options(parser: argparse.ArgumentParser) -> None:
    """The options ``train`` and ``compare`` share for each trial."""
    parser.add_argument("--num-cpus", type=positive_int, default=None,
                        help="logical CPUs of the local Ray this command starts (default: this machine's); "
                             "trials run as many at once as they allow, e.g. 1 beside another run on 2 cores")
    parser.add_argument("--num-learners", type=non_negative_int, default=0,
                        help="RLlib learner processes per trial (default 0: learn in the trial's process); "
                             "PrefVeC takes 0 or 1")
    parser.add_argument("--env-set", action="append", default=[], metavar="NAME=VALUE",
                        help="an env keyword argument for training and evaluation (JSON value), e.g. "
                             "--env-set 'target_preference=[-100,1]' (quoted) or, on merge, --env-set initial_ego_speed_ms=0")
    parser.add_argument("--baselines", choices=BASELINE_PRESETS, default="matched",
                        help="the baselines' preset: matched (default: PrefVeC's network, replay and update "
                             "ratio) or paper (PPO, SAC, CPO, P3O as the paper's authors ran them)")


class _OneLineErrorParser(argparse.ArgumentParser):
    """argparse, but a bad argument prints one line (no usage dump) and exits with EXIT_BAD_INPUT."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineErrorParser(prog="prefvec", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineErrorParser)

    train = commands.add_parser("train", help="train one algorithm on one env as a Tune experiment")
    train.add_argument("--env", required=True, help=f"env: {', '.join(sorted(ENVS))}")
    train.add_argument("--algo", required=True, help=f"algorithm: {', '.join(sorted(ALGORITHMS))}")
    train.add_argument("--episodes", required=True, type=positive_int, help="episode budget")
    train.add_argument("--seed", type=non_negative_int, default=0, help="trial seed (default 0)")
    train.add_argument("--num-env-runners", type=non_negative_int, default=0,
                       help="remote env runners; 0 samples in the trial's process (default 0)")
    train.add_argument("--storage", default=DEFAULT_STORAGE,
                       help=f"Tune storage directory (default ./{DEFAULT_STORAGE})")
    train.add_argument("--address", default=None,
                       help="address of a running Ray cluster (HOST:PORT, ray://HOST:PORT or auto); "
                            "default: start a local Ray with this machine's CPUs")
    train.add_argument("--eval-interval", type=positive_int, default=None,
                       help="evaluate every N training episodes (default: the env's, at most the budget)")
    train.add_argument("--eval-episodes", type=positive_int, default=None,
                       help="episodes per evaluation (default: the env's)")
    _add_trial_options(train)
    train.add_argument("--time-limit", choices=TIME_LIMIT_MODES, default="terminal",
                       help="the env's time limit ends episodes as terminal (default, the paper's runs) "
                            "or truncates them (algorithms bootstrap there)")

    compare = commands.add_parser("compare", help="train several algorithms x seeds on one env in one Tune run")
    compare.add_argument("--env", required=True, help=f"env: {', '.join(sorted(ENVS))}")
    compare.add_argument("--algos", required=True,
                         help=f"comma-separated algorithms: {', '.join(sorted(ALGORITHMS))}")
    compare.add_argument("--seeds", type=positive_int, default=3,
                         help="number of seeds, --first-seed onwards (default 3: seeds 0, 1, 2)")
    compare.add_argument("--first-seed", type=non_negative_int, default=0,
                         help="the first seed (default 0); e.g. --seeds 2 --first-seed 1 runs seeds 1 and 2 "
                              "beside an experiment that already holds seed 0")
    compare.add_argument("--episodes", required=True, type=positive_int, help="episode budget of each trial")
    compare.add_argument("--num-env-runners", type=non_negative_int, default=0,
                         help="remote env runners per trial (default 0)")
    compare.add_argument("--storage", default=DEFAULT_STORAGE,
                         help=f"Tune storage directory (default ./{DEFAULT_STORAGE})")
    compare.add_argument("--address", default=None, help="address of a running Ray cluster (default: local Ray)")
    compare.add_argument("--eval-interval", type=positive_int, default=None,
                         help="evaluate every N training episodes (default: the env's, at most the budget)")
    compare.add_argument("--eval-episodes", type=positive_int, default=None,
                         help="episodes per evaluation (default: the env's)")
    _add_trial_options(compare)
    compare.add_argument("--time-limit", choices=TIME_LIMIT_MODES, default="terminal",
                         help="the env's time limit, the same for every algorithm: terminal (default, the "
                              "paper's runs) or truncate (bootstrap there)")
    compare.add_argument("--stop-at", type=positive_int, default=None,
                         help="stop each trial at this many episodes; the curriculum still splits --episodes "
                              "(e.g. --episodes 90000 --stop-at 20000)")
    compare.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                         help="a PrefVeCConfig.training() setting for the PrefVeC variants (JSON value), e.g. "
                              "--set td_loss=huber; repeat for several")
    compare.add_argument("--curriculum", action="append", default=[], metavar="NAME=VALUE",
                         help="a PrefVeCConfig.curriculum() setting for the PrefVeC variants, e.g. "
                              "--curriculum max_tasks=3")
    compare.add_argument("--omnisafe-set", action="append", default=[], metavar="NAME=VALUE",
                         help="an OmniSafe setting for cpo and p3o (custom_cfgs; JSON value, dotted name), e.g. "
                              "--omnisafe-set algo_cfgs.steps_per_epoch=20000; repeat for several")
    compare.add_argument("--rllib-set", action="append", default=[], metavar="NAME=VALUE",
                         help="an RLlib setting for dqn, ppo and sac over their preset's (JSON value): a "
                              "config.training() argument, e.g. --rllib-set lr=0.001, or a model config entry, "
                              "e.g. --rllib-set 'model_config.fcnet_hiddens=[64,32]'; repeat for several")
    compare.add_argument("--resume", action="store_true",
                         help="continue the newest interrupted comparison of --env in --storage; finished "
                              "trials are not redone. With a later --stop-at than it was started with, its "
                              "trials continue from their last checkpoints to the new one")

    report = commands.add_parser("report", help="tables (markdown, CSV) and plots of a comparison experiment")
    report.add_argument("experiment", nargs="+",
                        help="the experiment folder `prefvec compare` printed; several are reported as one")
    report.add_argument("--out", default=None,
                        help="output folder (default: <experiment>/report; needed for several experiments)")
    report.add_argument("--label-by", action="append", default=[], metavar="SETTING",
                        help="rows (and lines) per value of this setting, e.g. target_preference for "
                             "experiments run at different w_T; an env option, a PrefVeC or baseline "
                             "override, or episodes ...; repeat for several")

    archive = commands.add_parser("archive", help="a small copy of experiments' finished trials, for `prefvec report`")
    archive.add_argument("experiment", nargs="+", help="experiment folders `prefvec compare` printed")
    archive.add_argument("--out", required=True,
                         help="the archive folder (new, or an archive to add the trials not yet in it to)")

    evaluate = commands.add_parser("evaluate", help="run a trained PrefVeC library under any preference w (GPE + GPI)")
    evaluate.add_argument("checkpoint", help="a PrefVeC checkpoint folder, or the trial folder holding it")
    evaluate.add_argument("--w", action="append", type=_preference, default=None,
                          help="a preference, comma-separated (e.g. -1000,1); repeat for several (default w_T)")
    evaluate.add_argument("--episodes", type=positive_int, default=100, help="episodes per (w, policy) (default 100)")
    evaluate.add_argument("--seed", type=non_negative_int, default=None,
                          help="env seed (default the trial's: it replays the episodes of the trial's evaluation rounds)")
    evaluate.add_argument("--policy", default="gpi",
                          help="comma-separated: gpi (all trained heads), last (the last head), task:K (default gpi)")
    evaluate.add_argument("--render", choices=("ansi", "rgb_array"), default=None,
                          help="ansi: print the first episodes' frames (GridWorld); rgb_array: with --video")
    evaluate.add_argument("--video", default=None, help="write the first episodes to this .gif or .mp4")
    evaluate.add_argument("--video-episodes", type=positive_int, default=3, help="episodes recorded (default 3)")
    return parser


def _preference(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _evaluate(args: argparse.Namespace) -> int:
    from rllib_prefvec.harness.library_evaluation import evaluate, format_table

    policies = [name.strip() for name in args.policy.split(",") if name.strip()]
    try:
        result = evaluate(args.checkpoint, w=args.w, episodes=args.episodes, seed=args.seed, policies=policies,
                          video=args.video, video_episodes=args.video_episodes, render=args.render)
    except ValueError as error:
        print(f"prefvec evaluate: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(format_table(result))
    if args.video:
        print(f"prefvec evaluate: wrote {args.video}")
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    from rllib_prefvec.harness.report import write_report

    try:
        written = write_report(args.experiment, args.out, tuple(args.label_by))
    except (ValueError, FileNotFoundError, NotADirectoryError) as error:
        print(f"prefvec report: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in written:
        if path.suffix == ".md":
            print(path.read_text())
    print("prefvec report: wrote " + ", ".join(str(path) for path in written))
    return EXIT_OK


def _archive(args: argparse.Namespace) -> int:
    from rllib_prefvec.harness.archive import archive_experiments

    try:
        written, unfinished = archive_experiments(args.experiment, args.out)
    except (ValueError, FileNotFoundError, NotADirectoryError) as error:
        print(f"prefvec archive: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for trial in unfinished:
        print(f"prefvec archive: left behind {trial.algo} seed {trial.seed} on {trial.env}: "
              f"unfinished at {trial.episodes_reached:,} episodes")
    print(f"prefvec archive: wrote {len(written)} trial{'' if len(written) == 1 else 's'} to {args.out}"
          + "".join(f"\n  {path.name}" for path in written))
    return EXIT_OK


def _compare(args: argparse.Namespace) -> int:
    algos = [name.strip() for name in args.algos.split(",") if name.strip()]
    try:
        get_env(args.env)
        if not algos:
            raise ValueError("--algos needs at least one algorithm")
        for algo in algos:
            get_algorithm(algo)
        if len(set(algos)) != len(algos):
            raise ValueError(f"--algos names an algorithm twice: {args.algos}")
        check_storage(args.storage)
        check_num_learners(algos, args.num_learners)
        training, curriculum = parse_settings(args.set, "--set"), parse_settings(args.curriculum, "--curriculum")
        env_options = check_env_settings(args)
        omnisafe_settings = check_omnisafe_settings(args, algos)
        rllib_settings = parse_settings(args.rllib_set, "--rllib-set")
        from rllib_prefvec.harness.compare import check_rllib_settings

        check_rllib_settings(args.env, algos, args.episodes, args.baselines, rllib_settings)
        check_num_cpus(args.num_cpus, args.address)
        if args.address is not None:
            check_cluster_address(args.address)
    except (ValueError, ConnectionError) as error:
        print(f"prefvec compare: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT

    from rllib_prefvec.harness.compare import run_comparison

    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    print(f"prefvec compare: {', '.join(algos)} on {args.env}, seed(s) {', '.join(map(str, seeds))}, "
          f"{args.episodes} episodes "
          f"each, {args.num_env_runners} env runner(s) per trial" + (" (resuming)" if args.resume else ""),
          flush=True)
    try:
        outcome = run_comparison(
            env=args.env, algos=algos, seeds=seeds, episodes=args.episodes,
            storage=args.storage, num_env_runners=args.num_env_runners, address=args.address, num_cpus=args.num_cpus,
            eval_interval_episodes=args.eval_interval, eval_episodes=args.eval_episodes, resume=args.resume,
            time_limit=args.time_limit, stop_at_episodes=args.stop_at, num_learners=args.num_learners,
            prefvec_training=training, prefvec_curriculum=curriculum, baselines=args.baselines,
            env_options=env_options, omnisafe_settings=omnisafe_settings, rllib_settings=rllib_settings,
        )
    except (ValueError, ConnectionError) as error:
        print(f"prefvec compare: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for label, error in sorted(outcome.errors.items()):
        print(f"prefvec compare: trial {label} failed: {error}", file=sys.stderr)
    done = len(outcome.trial_paths) - len(outcome.errors) - len(outcome.unfinished)
    print(f"prefvec compare: {done} of {len(outcome.trial_paths)} trials done. Results: {outcome.experiment_path}")
    if outcome.unfinished:
        print(f"  interrupted before their budget: {', '.join(outcome.unfinished)}; continue them with the same "
              "command and --resume")
    print(f"  table and plots: prefvec report {outcome.experiment_path}")
    return EXIT_TRIAL_FAILED if outcome.errors or outcome.unfinished else EXIT_OK


def _train_through_compare(args: argparse.Namespace) -> int:
    """OmniSafe algorithms are not RLlib trainables: one seed of them runs as a one-trial comparison."""
    if args.num_env_runners:
        print(f"prefvec train: error: {args.algo} is OmniSafe's and samples in its own worker process; "
              "leave out --num-env-runners", file=sys.stderr)
        return EXIT_BAD_INPUT
    from rllib_prefvec.harness.compare import run_comparison

    print(f"prefvec train: {args.algo} (OmniSafe, in its own process) on {args.env}, {args.episodes} episodes, "
          f"seed {args.seed}", flush=True)
    try:
        outcome = run_comparison(env=args.env, algos=[args.algo], seeds=[args.seed], episodes=args.episodes,
                                 storage=args.storage, address=args.address, num_cpus=args.num_cpus,
                                 eval_interval_episodes=args.eval_interval, eval_episodes=args.eval_episodes,
                                 time_limit=args.time_limit, baselines=args.baselines,
                                 env_options=parse_settings(args.env_set, "--env-set"))
    except ConnectionError as error:  # the cluster refused this machine's Ray token
        print(f"prefvec train: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for label, error in outcome.errors.items():
        print(f"prefvec train: the trial failed: {error}", file=sys.stderr)
    print(f"prefvec train: {'failed' if outcome.errors else 'done'}. Results: {outcome.experiment_path}")
    return EXIT_TRIAL_FAILED if outcome.errors else EXIT_OK


def _train(args: argparse.Namespace) -> int:
    try:
        get_env(args.env)
        get_algorithm(args.algo)
        check_storage(args.storage)
        check_num_learners([args.algo], args.num_learners)
        check_env_settings(args)
        check_num_cpus(args.num_cpus, args.address)
        if args.address is not None:
            check_cluster_address(args.address)
    except (ValueError, ConnectionError) as error:
        print(f"prefvec train: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if get_algorithm(args.algo).kind == "omnisafe":
        return _train_through_compare(args)

    from rllib_prefvec.harness.training import run_training

    print(f"prefvec train: {args.algo} on {args.env}, {args.episodes} episodes, seed {args.seed}, "
          f"{args.num_env_runners} env runner(s)", flush=True)
    try:
        outcome = run_training(
            env=args.env,
            algo=args.algo,
            episodes=args.episodes,
            seed=args.seed,
            num_env_runners=args.num_env_runners,
            storage=args.storage,
            address=args.address,
            num_cpus=args.num_cpus,
            eval_interval_episodes=args.eval_interval,
            eval_episodes=args.eval_episodes,
            time_limit=args.time_limit,
            num_learners=args.num_learners,
            baselines=args.baselines,
            env_options=parse_settings(args.env_set, "--env-set"),
        )
    except ConnectionError as error:  # the cluster refused this machine's Ray token
        print(f"prefvec train: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if outcome.error is not None:
        print(f"prefvec train: the trial failed: {outcome.error}", file=sys.stderr)
        for env_traceback in outcome.env_errors:
            print(f"prefvec train: the env raised:\n{env_traceback}", file=sys.stderr)
        print(f"prefvec train: partial results are in {outcome.trial_path}", file=sys.stderr)
        return EXIT_TRIAL_FAILED
    episodes_done = int(outcome.last_result.get("episodes_total", 0))
    if episodes_done < args.episodes:  # Ctrl-C or SIGTERM
        print(f"prefvec train: stopped at {episodes_done} of {args.episodes} episodes. Results: "
              f"{outcome.experiment_path}\n  `prefvec compare` runs continue with --resume; a train run starts again")
        return EXIT_TRIAL_FAILED
    print(f"prefvec train: done. Results: {outcome.experiment_path}")
    print(f"  metrics per iteration: {outcome.trial_path}/progress.csv and result.json")
    print(f"  final checkpoint:      {outcome.checkpoint_path}")
    return EXIT_OK


def _attach_preference_values(argv: Sequence[str]) -> list[str]:
    """``--w -1000,1`` as ``--w=-1000,1``: argparse reads a value starting with '-' as an option."""
    argv, joined = list(argv), []
    while argv:
        token = argv.pop(0)
        joined.append(f"--w={argv.pop(0)}" if token == "--w" and argv else token)
    return joined


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``prefvec`` console script."""
    args = build_parser().parse_args(_attach_preference_values(sys.argv[1:] if argv is None else argv))
    if args.command == "train":
        return _train(args)
    if args.command == "compare":
        return _compare(args)
    if args.command == "report":
        return _report(args)
    if args.command == "archive":
        return _archive(args)
    if args.command == "evaluate":
        return _evaluate(args)
    raise AssertionError(f"unhandled command {args.command}")


if __name__ == "__main__":
    sys.exit(main())

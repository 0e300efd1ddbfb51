"""``errp rl`` (one experiment or a small sweep) and ``errp reproduce`` (the paper's RL
evaluation end to end).

Examples::

    errp rl --method no_feedback --seeds 3 --json
    errp rl --method full_access --feedback oracle --accuracy 0.8 --out runs/fa
    errp rl --method robust,simple --trajectories 20 --feedback subject --subject S02,S04
    errp rl --settings my_settings.json --out runs/x
    errp rl --protocol authors --method full_access --feedback oracle --accuracy 0.8 --seeds 5
    errp reproduce --quick --out reproduce-quick            # the authors' protocol
    errp reproduce --quick --protocol errp-lab --out q-lab  # ErrP Lab's own testbed

Heavy modules (torch, the EEG stack) are imported inside the handlers, so ``errp --help``
answers at once.
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import sys
from pathlib import Path

from games.sap import PAPER_GAME_ORDER
from rl.settings import PROTOCOLS

logger = logging.getLogger(__name__)

_FEEDBACK_ALIASES = {
    "none": "none",
    "oracle": "flip_oracle",
    "flip_oracle": "flip_oracle",
    "subject": "simulated_subject",
    "simulated_subject": "simulated_subject",
    "session": "stored_session",
    "stored_session": "stored_session",
}


PROTOCOL_HELP = {
    "errp-lab": "ErrP Lab's testbed (the paper's 10x10 maze, fixed start, sparse reward)",
    "authors": "the authors' published testbed (their 8x8 maze, random start, dense reward, "
    "their agent; maze only), the only one with published baselines",
}


def add_protocol_argument(parser: argparse.ArgumentParser, *, default: str) -> None:
    """``--protocol`` (one of :data:`rl.settings.PROTOCOLS`), the same for every command."""
    parser.add_argument(
        "--protocol",
        default=default,
        choices=PROTOCOLS,
        help="; ".join(
            f"{name}{' (default)' if name == default else ''}: {PROTOCOL_HELP[name]}"
            for name in PROTOCOLS
        ),
    )


def _csv(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def add_rl_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "rl",
        help="train a Bayesian DQN agent with implicit human feedback",
        description=(
            "Train BDQN on a game with a feedback method; comma-separated --method, "
            "--subject or --accuracy values run a small sweep over their product. Writes "
            "settings.json, result.json and episodes.csv per experiment under --out."
        ),
    )
    parser.add_argument("--game", default="maze", choices=PAPER_GAME_ORDER)
    add_protocol_argument(parser, default="errp-lab")
    parser.add_argument(
        "--method",
        default="no_feedback",
        help="no_feedback | full_access | robust | simple | no_baseline | no_beta | advantage "
        "(the pre-registered primary variant; comma-separated for several)",
    )
    parser.add_argument(
        "--feedback",
        default=None,
        choices=sorted(_FEEDBACK_ALIASES),
        help="observer: none, oracle (label-flip oracle, a calibration device), subject "
        "(simulated subject + zero-shot decoder), session (stored decoded labels); default: "
        "none for no_feedback, subject otherwise",
    )
    parser.add_argument("--accuracy", default="0.8", help="flip-oracle accuracy p (comma list)")
    parser.add_argument("--subject", default="S01", help="simulated subject id(s), comma list")
    parser.add_argument("--session", default=None, help="decoded-labels JSON of a stored session")
    parser.add_argument("--trajectories", type=int, default=20, help="K MCTS trajectories")
    parser.add_argument(
        "--selection",
        default="first",
        choices=("first", "coverage"),
        help="trajectory methods: the first K won MCTS trajectories (the paper) or those that "
        "add the most new state-action pairs per pair shown (fewer queries)",
    )
    parser.add_argument(
        "--label-noise",
        type=float,
        default=0.0,
        metavar="EPS",
        help="robust, advantage, no_baseline, no_beta: the share of labels J1 assumes flipped "
        "(0, the paper: every label is the truth)",
    )
    parser.add_argument(
        "--beta-at",
        default="step",
        choices=("step", "replay"),
        help="when beta(e) weighs the auxiliary reward: as stored (the paper) or as replayed",
    )
    parser.add_argument("--seeds", type=int, default=10, help="number of seeds (0..N-1)")
    parser.add_argument("--seed-list", default=None, help="explicit seeds, e.g. 3,7,11")
    parser.add_argument("--max-episodes", type=int, default=None, help="episode cap per run")
    parser.add_argument(
        "--observation",
        default="onehot",
        choices=("onehot", "onehot_joint", "normalised", "pixels"),
    )
    parser.add_argument("--settings", default=None, help="a settings JSON (overrides the rest)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    parser.add_argument("--out", default=None, help="folder for the results")
    parser.add_argument("--json", action="store_true", help="print the summaries as JSON")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=rl_command)
    return parser


def build_settings(args: argparse.Namespace) -> list:
    """The experiments an ``errp rl`` command line asks for."""
    from rl.settings import SOFT_Q_METHODS, FeedbackSettings, Settings, ShapingSettings

    if args.settings:
        return [Settings.from_json(Path(args.settings).read_text())]
    seeds = (
        tuple(int(s) for s in _csv(args.seed_list)) if args.seed_list else tuple(range(args.seeds))
    )
    out = []
    methods = _csv(args.method)
    for method in methods:
        kind = _FEEDBACK_ALIASES[args.feedback] if args.feedback else None
        if kind is None:
            kind = "none" if method == "no_feedback" else "simulated_subject"
        if method == "no_feedback":
            kind = "none"
        if kind == "flip_oracle":
            feedbacks = [
                FeedbackSettings(kind=kind, accuracy=float(p)) for p in _csv(args.accuracy)
            ]
        elif kind == "simulated_subject":
            feedbacks = [FeedbackSettings(kind=kind, subject=s) for s in _csv(args.subject)]
        elif kind == "stored_session":
            feedbacks = [FeedbackSettings(kind=kind, session_path=args.session)]
        else:
            feedbacks = [FeedbackSettings()]
        for feedback in feedbacks:
            kwargs = {
                "game": args.game,
                "protocol": args.protocol,
                "method": method,
                "n_trajectories": args.trajectories,
                "feedback": feedback,
                "observation": args.observation,
                "seeds": seeds,
            }
            if args.max_episodes:
                kwargs["max_episodes"] = args.max_episodes
            kwargs["shaping"] = ShapingSettings(
                trajectory_selection=args.selection,
                beta_at=args.beta_at,
                # J1's label model: only for the methods that fit one (the sweep's others
                # keep the paper's settings, and their result names say so).
                label_noise=args.label_noise if method in SOFT_Q_METHODS else 0.0,
            )
            out.append(Settings(**kwargs))
    return out


def _slug(settings) -> str:
    return f"{settings.game}-{settings.label}-{settings.feedback.label}".replace(":", "_").replace(
        "/", "_"
    )


def rl_command(args: argparse.Namespace) -> int:
    from rl.sweep import run_sweep

    try:
        settings_list = build_settings(args)
    except ValueError as error:
        logger.error("%s", error)
        return 2
    results = run_sweep(
        settings_list,
        args.workers,
        show_progress=not args.no_progress and not args.json,
        description="errp rl",
    )
    from rl.report import summaries_with_ratios
    from rl.survival import format_ratio

    summaries = []
    for result, summary in zip(results, summaries_with_ratios(results), strict=True):
        summaries.append(summary)
        if args.out:
            folder = Path(args.out) / _slug(result.settings) if len(results) > 1 else Path(args.out)
            result.write(folder)
    if args.json:
        json.dump(summaries if len(summaries) > 1 else summaries[0], sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for s in summaries:
            ce = s["complete_episode"]
            q = s["queries"]
            print(
                f"{s['label']:<16} {s['feedback']:<14} median complete episode "
                f"{_median_text(ce, s['cap'])} ({s['n_completed']}/{s['n_runs']} completed, "
                f"cap {s['cap']}; mean {ce['mean']:.1f} +/- {ce['std']:.1f} with censored runs "
                f"at the cap)  queries {q['mean']:.0f}"
                + (
                    f"  speed-up vs no feedback {format_ratio(s['speedup_vs_no_feedback'])}"
                    if "speedup_vs_no_feedback" in s
                    else ""
                )
                + (
                    "  fewer queries than full access "
                    + format_ratio(s["queries_saved_vs_full_access"], unit="%", scale=100)
                    if "queries_saved_vs_full_access" in s
                    else ""
                )
            )
    return 0


def _median_text(ce: dict, cap: int) -> str:
    def one(value: float | None) -> str:
        return f">{cap}" if value is None else f"{value:.0f}"

    return (
        f"{one(ce.get('median'))} [95% CI {one(ce.get('median_low'))}-{one(ce.get('median_high'))}]"
    )


def add_reproduce_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's results end to end",
        description=(
            "Run the paper's RL evaluation on the simulated cohort (no feedback, full access, "
            "robust shaping with 10 and 20 trajectories, the pre-registered primary variant, "
            "simple / no-baseline / no-beta, and the flip-oracle calibration beside the "
            "authors' published runs), plus the decoding table, and write OUT/report.md, "
            "OUT/results.json and the figures. Every plan is fixed in rl.reproduce "
            "(AUTHORS_FULL_PLAN, AUTHORS_QUICK_PLAN, FULL_PLAN, QUICK_PLAN)."
        ),
    )
    add_protocol_argument(parser, default="authors")
    parser.add_argument(
        "--quick", action="store_true",
        help="the protocol's quick plan: 3 seeds, 2 subjects, cap 300 episodes (measured: "
        "3-7 min on 2 cores for the authors' protocol, within its 10-min budget; the full plan "
        "takes hours)",
    )  # fmt: skip
    parser.add_argument(
        "--seed-list", default=None, help="explicit seeds for every experiment, e.g. 0,1,2"
    )
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    parser.add_argument("--seeds", type=int, default=None, help="override the number of seeds")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=reproduce_command)
    return parser


def reproduce_command(args: argparse.Namespace) -> int:
    from rl.reproduce import reproduce

    try:
        seed_list = [int(s) for s in _csv(args.seed_list)] if args.seed_list else None
    except ValueError:
        logger.error("--seed-list must be comma-separated integers, got %r", args.seed_list)
        return 2
    results = reproduce(
        Path(args.out),
        quick=args.quick,
        workers=args.workers,
        n_seeds=args.seeds,
        show_progress=not args.no_progress,
        protocol=args.protocol,
        seed_list=seed_list,
    )
    print(f"wrote {Path(args.out) / 'report.md'} and {Path(args.out) / 'results.json'}")
    rl = results.get("rl", {}).get("maze", {})
    for method in itertools.islice(rl, 20):
        entry = rl[method]
        print(
            f"  {method:<16} median complete episode "
            f"{_median_text(entry['complete_episode'], entry['cap'])}, "
            f"{entry['n_completed']}/{entry['n_runs']} completed"
        )
    return 0

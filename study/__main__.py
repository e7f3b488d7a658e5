"""``python -m study {rig, run, sweep, bench, f16}``: the virtual rigs, the comparison study, speed,
the F-16 ground vibration test."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import matplotlib

from nlrdm.cli import OneLineParser, run_command


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m study", description="nlrdm comparison study")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    rig = commands.add_parser("rig", help="the virtual wing rig's first five flexible modes")
    rig.add_argument("--json", action="store_true")
    run = commands.add_parser("run", help="the comparison study and its report")
    run.add_argument("--quick", action="store_true", help="reduced study for CI (< 2 min)")
    run.add_argument("--out", default="reports", help="report folder (default: reports)")
    sweep = commands.add_parser("sweep", help="parameter sweeps")
    from study.sweep import add_arguments

    add_arguments(sweep)
    bench = commands.add_parser("bench", help="speed, measured side by side")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument("--quick", action="store_true", help="smaller sizes")
    bench.add_argument("--rules", action="store_true",
                       help="the selection-rule check against known sparse models instead")
    f16 = commands.add_parser("f16", help="the F-16 ground vibration test, end to end")
    f16.add_argument("--data", help="folder of the benchmark's .mat files")
    f16.add_argument("--json", action="store_true", help="print one JSON object")
    f16.add_argument("--out", help="write the figures into this folder")
    return parser


def _f16(args: argparse.Namespace) -> str:
    from study.f16.analysis import analyse
    from study.f16.data import find_data
    from study.f16.summary import figures, format_result

    result = analyse(find_data(args.data))
    if args.out:
        figures(result, Path(args.out))
    return json.dumps(result.to_dict(), indent=2) if args.json else format_result(result)


def _rig(args: argparse.Namespace) -> str:
    from study.rigs import rig_summary

    summary = rig_summary()
    if args.json:
        return json.dumps(summary, indent=2)
    return "\n".join(
        f"mode {number}: {mode['frequency_hz']:8.2f} Hz  zeta {100 * mode['damping_ratio']:.2f} %"
        f"  m {mode['modal_mass']:.2f} kg  {'sym ' if mode['symmetric'] else 'anti'}"
        f"  store {100 * mode['store_participation']:.1f} %"
        for number, mode in enumerate(summary["modes"], start=1))


def _run(args: argparse.Namespace) -> str:
    from study.report import write_report

    return f"report written to {write_report(args.out, quick=args.quick)}"


def _sweep(args: argparse.Namespace) -> str:
    from study.sweep import main

    return main(args)


def _bench(args: argparse.Namespace) -> str:
    if args.rules:
        from study.bench.rules import print_rules, run_rule_check

        result, text = run_rule_check(), print_rules
    else:
        from study.bench import print_bench, run_bench

        result, text = run_bench(quick=args.quick), print_bench
    return json.dumps(result, indent=2) if args.json else text(result)


def main(argv: Sequence[str] | None = None) -> int:
    """Run a study command; returns the exit status (errors as :func:`nlrdm.cli.run_command`)."""
    # the study's figures are only written to files: no display needed, chosen once, here
    matplotlib.use("Agg")
    return run_command("study", _parser(), {"rig": _rig, "run": _run, "sweep": _sweep,
                                            "bench": _bench, "f16": _f16}, argv)


if __name__ == "__main__":
    sys.exit(main())

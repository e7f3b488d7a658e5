"""The command line: ``nlrdm modal``, ``nlrdm identify``, ``nlrdm diagnose`` (DESIGN.md).

``--json`` prints one JSON object on standard output and nothing else there. A user's mistake is
reported on standard error in one line with a non-zero exit, never as a traceback.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import math
import os
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from nlrdm.errors import NlrdmError, OptionError, RecordError
from nlrdm.io.read import read_json, read_record
from nlrdm.io.write import guard_output, json_text, plan_outputs, staged_folder, write_json
from nlrdm.model.settings import DEFAULT_SEED, MEASURE_EDGE
from nlrdm.nonlinear.library import EFFECTS, LIBRARIES
from nlrdm.nonlinear.regression import SPLITS
from nlrdm.nonlinear.selection.rules import DEFAULT_SELECT, SELECTS
from nlrdm.records import ModalRecord, check_band, check_decayed, check_modes

if TYPE_CHECKING:  # the command line imports the heavy modules only when a command needs them
    from nlrdm.diagnosis.suspects import DiagnosisReport
    from nlrdm.linear.modal import ModalAnalysis, ModalModel
    from nlrdm.model.equation import ModalEquation
    from nlrdm.nonlinear.identify import Identification

EXIT_USER_ERROR = 2
MASS_RTOL = 1e-6
"""Relative difference beyond which a model's modal mass contradicts its record's."""


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are OptionError: one line, like every other error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise OptionError(message)


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="nlrdm", description="Nonlinear Resonant Decay Method")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    modal = commands.add_parser("modal", help="linear modal model from burst-random, random, "
                                "multisine or sweep records (the estimator is picked from them)")
    modal.add_argument("records", nargs="+", help="physical records (.npz, .csv, .uff, .mat)")
    modal.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                       help="band (Hz); default: the whole excited band")
    modal.add_argument("--modes", type=int, help="number of modes to keep")
    modal.add_argument("--out", help="save the modal model (JSON) here")
    modal.add_argument("--plots", help="write the stabilization diagram into this folder")
    modal.add_argument("--json", action="store_true", help="print the model as JSON")
    _add_record_options(modal)

    identify = commands.add_parser("identify", help="nonlinear modal equation of one mode")
    identify.add_argument("records", nargs="+", metavar="RECORD",
                          help="modal records, or physical records with --modal; several records "
                               "(e.g. levels) are fitted jointly by one equation")
    identify.add_argument("--modal", help="modal model (JSON from nlrdm modal) for a physical record")
    identify.add_argument("--mode", type=int, help="appropriated mode (1-based)")
    identify.add_argument("--library", default="cubic", choices=sorted(LIBRARIES))
    identify.add_argument("--add", action="append", default=[], metavar="EFFECT",
                          choices=sorted(EFFECTS), help="add an effect's terms to the library")
    identify.add_argument("--modes", type=_mode_list, help="retained nonlinear modes, e.g. 1,2,3")
    identify.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                          help="integration band (Hz)")
    window = identify.add_mutually_exclusive_group()
    window.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"),
                        help="fit window (s): first and last fitted times, for a response that "
                        "does not decay (a sweep's passage through resonance)")
    window.add_argument("--free-decay", action="store_true",
                        help="fit the free decay alone, from where the appropriated force ends "
                             "(several records: the latest end): damping free of whatever follows "
                             "the force (transform leakage, unretained modes)")
    identify.add_argument("--seed", type=_seed, default=DEFAULT_SEED, help="seed of the random half split")
    identify.add_argument("--split", default="random", choices=SPLITS,
                          help="validation samples: random half (the paper's) or contiguous blocks")
    identify.add_argument("--select", default=DEFAULT_SELECT, choices=SELECTS,
                          help="score the model size is chosen by: equation error or windowed "
                               "simulation error (default: %(default)s)")
    identify.add_argument("--measure-edge", type=float, default=MEASURE_EDGE, metavar="FACTOR",
                          help="lower edge of the windowed simulation error's band, x the "
                               "integration band's (default %(default)g; 1: the regression's band)")
    _add_record_options(identify)
    identify.add_argument("--out", help="save the identified equation (JSON) here")
    identify.add_argument("--json", action="store_true", help="print the result as JSON")

    diagnose = commands.add_parser("diagnose", help="where a model fails and what it misses")
    diagnose.add_argument("record", help="modal record, or physical record with --modal")
    diagnose.add_argument("--model", required=True, help="identified equation (JSON)")
    diagnose.add_argument("--modal", help="modal model (JSON) for a physical record")
    diagnose.add_argument("--seed", type=_seed, help="seed of the split (default: the model's)")
    diagnose.add_argument("--plots", help="write diagnostic figures into this folder")
    diagnose.add_argument("--json", action="store_true", help="print the diagnosis as JSON")
    return parser


def _add_record_options(parser: argparse.ArgumentParser) -> None:
    """How to read a physical record: the driving points, and a .mat file's variables."""
    group = parser.add_argument_group("physical records (.mat variables default to the F-16 "
                                      "benchmark's Force, Acceleration, Fs, Voltage)")
    group.add_argument("--shaker-sensor", type=_index_list, metavar="I,J",
                       help="0-based sensor collocated with each shaker")
    group.add_argument("--force-var", default="Force", help=".mat variable of the shaker forces")
    group.add_argument("--accel-var", default="Acceleration",
                       help=".mat variable of the accelerations")
    group.add_argument("--fs-var", default="Fs", help=".mat variable of the sampling rate")
    group.add_argument("--fs", type=float, help="sampling rate (Hz), overriding the file's")
    group.add_argument("--reference-var", default="Voltage",
                       help=".mat variable of the signal generator's output (optional)")


def _read_options(args: argparse.Namespace) -> dict:
    """Keyword options of ``read_record`` from the command line."""
    from nlrdm.io.mat import MatVariables

    shaker = args.shaker_sensor
    mat = MatVariables(force=args.force_var, accel=args.accel_var, fs_var=args.fs_var, fs=args.fs,
                       reference=args.reference_var,
                       **({"shaker_sensor": shaker} if shaker is not None else {}))
    return {"shaker_sensor": shaker, "mat": mat}


def _index_list(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of sensor indices: {text!r}") from None


def _mode_list(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of mode numbers: {text!r}") from None


def _seed(text: str) -> int:
    try:
        seed = int(text)
    except ValueError:
        seed = -1
    if seed < 0:
        raise argparse.ArgumentTypeError(f"not a seed (an integer >= 0): {text!r}")
    return seed


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    return run_command("nlrdm", _parser(), {"modal": _modal, "identify": _identify,
                                            "diagnose": _diagnose}, argv)


Command = Callable[[argparse.Namespace], str | None]
"""A command: runs on the parsed arguments, returns what to print on standard output."""


def run_command(prog: str, parser: argparse.ArgumentParser, commands: Mapping[str, Command],
                argv: Sequence[str] | None = None) -> int:
    """Parse `argv`, run its command with numpy's floating-point errors raised; the exit status.

    While the command runs, standard output's file descriptor points at the null device, so
    that nothing native code prints there (LAPACK's ``** On entry to ...``) can break ``--json``;
    the command's own text is printed after. Every refusal is one line on standard error,
    ``<prog>: error: <reason>``, and exit status 2. Numerics that overflow or go invalid, or a
    linear-algebra routine that fails, are refused the same way, naming the command's input files.
    """
    try:
        args = parser.parse_args(argv)
        with _native_stdout_silenced(), np.errstate(over="raise", divide="raise", invalid="raise"):
            text = commands[args.command](args)
    except NlrdmError as error:
        return _refuse(prog, str(error))
    except (FloatingPointError, np.linalg.LinAlgError) as error:
        return _refuse(prog, f"{_named_inputs(args)}: the arithmetic failed ({error}): the "
                             "values' magnitudes or their degeneracy leave no meaningful result")
    if text is not None:
        print(text)
    return 0


def _refuse(prog: str, reason: str) -> int:
    print(f"{prog}: error: {reason}", file=sys.stderr)
    return EXIT_USER_ERROR


def _named_inputs(args: argparse.Namespace) -> str:
    """The input files of a command line, for a message about all of them."""
    names = [*getattr(args, "records", ())]
    names += [getattr(args, key) for key in ("record", "model", "modal") if getattr(args, key, None)]
    return ", ".join(names) or "the input"


@contextmanager
def _native_stdout_silenced() -> Iterator[None]:
    """File descriptor 1 on the null device; C streams are flushed before it is restored."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # OpenBLAS's xerbla prints with C stdio, buffered
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def _output(args: argparse.Namespace, payload: dict, text: str) -> str:
    """JSON alone on stdout with --json, else readable text."""
    return json_text(payload, "standard output") if args.json else text


def _modal(args: argparse.Namespace) -> str:
    from nlrdm.linear.modal import analyse_modal

    for output in (args.out, args.plots):
        if output:
            guard_output(output, args.records)
    options = _read_options(args)
    records = [read_record(path, kind="physical", **options) for path in args.records]
    for record in records if args.band else ():
        check_band(record, tuple(args.band))
    analysis = analyse_modal(records, band_hz=tuple(args.band) if args.band else None,
                             n_modes=args.modes)
    model = analysis.model
    if args.plots:
        model = dataclasses.replace(model, estimation={
            **model.estimation, "figures": [_stabilization_figure(analysis, args.plots)]})
    if args.out:
        model.save(args.out)
    return _output(args, model.to_dict(), model.summary())


def _stabilization_figure(analysis: ModalAnalysis, folder: str) -> str:
    import matplotlib

    matplotlib.use("Agg")  # files only
    from nlrdm.plotting.linear import stabilization_figure

    return str(stabilization_figure(analysis, Path(folder)))


def _warn_if_ringing(path: str, record: ModalRecord) -> None:
    """A warning on standard error if the modal response has not decayed by the record's end."""
    warning = check_decayed(record)
    if warning:
        print(f"nlrdm: warning: {path}: {warning}", file=sys.stderr)


def _modal_record(path: str, modal_path: str | None, mode: int | None,
                  read_options: dict | None = None) -> ModalRecord:
    """A modal record from the file, transforming a physical one with the modal model.

    `mode` is the appropriated mode of a physical record; a modal record says its own.
    `read_options` are :func:`read_record`'s keyword options (driving points, .mat variables).
    """
    from nlrdm.nonlinear.transform import to_modal

    record = read_record(path, **(read_options or {}))
    if isinstance(record, ModalRecord):
        return record
    if modal_path is None:
        raise OptionError(f"{path} is a physical record: give the modal model with --modal")
    if mode is None:
        raise OptionError(f"{path} is a physical record: say which mode was appropriated with --mode")
    model = _load_modal_model(modal_path)
    transformed = to_modal(record, model.shapes, model.shapes_at_shakers, model.modal_mass, mode)
    return dataclasses.replace(transformed, source=f"{path} with {modal_path}")


def _load_modal_model(path: str) -> ModalModel:
    from nlrdm.linear.modal import ModalModel

    obj = read_json(path)
    try:
        model = ModalModel.from_dict(obj)
    except RecordError as error:
        raise RecordError(f"{path}: {error}") from None
    return model


def _identify(args: argparse.Namespace) -> str:
    from nlrdm.nonlinear.identify import identify
    from nlrdm.nonlinear.states import free_decay_start

    inputs = [*args.records] + ([args.modal] if args.modal else [])
    if args.out:
        guard_output(args.out, inputs)
    records = [_identified_record(path, args.modal, args.mode, _read_options(args))
               for path in args.records]
    start, stop = args.window or (None, None)
    if args.free_decay:
        start = max(free_decay_start(record) for record in records)
    result = identify(records, library=args.library, add=args.add, modes=args.modes,
                      seed=args.seed, band_hz=tuple(args.band) if args.band else None,
                      split=args.split, select=args.select, start=start, stop=stop,
                      measure_edge=args.measure_edge)
    for path, record in zip(args.records, records) if args.window is None else ():
        _warn_if_ringing(path, record)  # after the checks: a refusal stays one line
    payload = _identification_payload(result)
    if args.out:
        write_json(args.out, _identification_payload(result, timing=False))
    return _output(args, payload, result.equation.text() + "\n" + _scores(result.equation.validation))


def _identified_record(path: str, modal_path: str | None, mode: int | None,
                       read_options: dict) -> ModalRecord:
    """The modal record of one input; ``--mode`` overrides a modal file's own mode."""
    record = _modal_record(path, modal_path, mode, read_options)
    if mode is not None and mode != record.mode:
        check_modes(record, [mode])
        record = dataclasses.replace(record, mode=mode)
    return record


def _identification_payload(result: Identification, timing: bool = True) -> dict:
    """The identified equation's JSON (DESIGN.md) and the search's best model per size.

    The model file (``timing=False``) leaves the search's wall-clock time out: the same command
    writes the same bytes on every run.
    """
    return {**result.equation.to_dict(), "search": result.search.summary(timing),
            "records": [fit.to_dict() for fit in result.fits]}


def _scores(validation: dict) -> str:
    return "  ".join(f"{key} = {value:.4g}" if isinstance(value, float) else f"{key} = {value}"
                     for key, value in validation.items())


def _diagnose(args: argparse.Namespace) -> str:
    from nlrdm.diagnosis.suspects import diagnose

    inputs = [args.record, args.model] + ([args.modal] if args.modal else [])
    figures = _plan_figures(args.plots, inputs) if args.plots else ()
    equation = _load_equation(args.model)
    record = _modal_record(args.record, args.modal, equation.mode)
    _check_model_fits(args.model, equation, record)
    _warn_if_ringing(args.record, record)
    report = diagnose(record, equation, seed=args.seed)
    if args.plots:
        drawn = _diagnosis_figures(report, args.plots, figures, inputs)
        report = dataclasses.replace(report, figures=drawn)
    return _output(args, report.to_dict(), report.summary())


def _plan_figures(folder: str, inputs: Sequence[str]) -> tuple[str, ...]:
    """The names of the diagnosis figures, their paths checked before any work."""
    import matplotlib

    matplotlib.use("Agg")  # files only: no display is needed or wanted
    from nlrdm.plotting.diagnosis import DIAGNOSIS_FIGURES

    plan_outputs(folder, DIAGNOSIS_FIGURES, inputs)
    return DIAGNOSIS_FIGURES


def _diagnosis_figures(report: DiagnosisReport, folder: str, names: Sequence[str],
                       inputs: Sequence[str]) -> tuple[str, ...]:
    """Every figure of the diagnosis into `folder`, all written or none."""
    from nlrdm.plotting.diagnosis import diagnosis_figures

    with staged_folder(folder, names, inputs) as stage:
        drawn = diagnosis_figures(report, stage)
    return tuple(str(Path(folder) / path.name) for path in drawn)


def _load_equation(path: str) -> ModalEquation:
    from nlrdm.model.equation import ModalEquation

    obj = read_json(path)
    try:
        equation = ModalEquation.from_dict(obj)
    except (RecordError, OptionError) as error:
        raise type(error)(f"{path}: {error}") from None
    return equation


def _check_model_fits(path: str, equation: ModalEquation, record: ModalRecord) -> None:
    """A model file and the record it is diagnosed on must not contradict each other.

    They must speak of the same appropriated mode with the same modal mass (the scaling of the
    modal coordinates), and the settings the model records must fit the record.
    """
    if equation.mode != record.mode:
        raise RecordError(f"{path}: a model of mode {equation.mode}, but {record.source} is a "
                          f"burst appropriated at mode {record.mode}")
    mass = float(record.mass[record.mode - 1])
    if not math.isclose(equation.mass, mass, rel_tol=MASS_RTOL):
        raise RecordError(f"{path}: modal mass {equation.mass:.6g} kg of mode {equation.mode}, "
                          f"but {record.source} says {mass:.6g} kg")
    if equation.settings is None:
        return
    check_band(record, equation.settings.band_hz)
    check_modes(record, equation.settings.modes, f"{path}: 'modes'")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

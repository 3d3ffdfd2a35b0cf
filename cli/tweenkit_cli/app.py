"""The ``tweenkit`` command: a thin Typer app over the library.

Each command parses its options, makes one library call and renders the
result. Exit codes are mapped in exactly one place, :func:`main`:
0 success, 1 findings over a threshold, 2 usage error or bad input.
Reports go to stdout (or ``-o``); messages go to stderr.

Heavy modules (numpy, pygltflib, the library itself) are imported inside the
commands, so ``tweenkit --help`` stays fast; a run of one command imports and
builds only that command (:data:`COMMANDS`, :func:`build_app`).
"""
from __future__ import annotations

import os
import sys
import traceback
from contextlib import contextmanager
from typing import List, Optional

from . import exits

#: Command name -> (module of this package, function), in ``--help`` order. The commands
#: are plain functions; :func:`build_app` imports and registers them.
COMMANDS = {
    "resample": ("resample_cmd", "resample"),
    "inspect": ("inspect_cmd", "inspect"),
    "compare": ("compare_cmd", "compare"),
    "check": ("check_cmd", "check"),
    "gimbal": ("gimbal_cmd", "gimbal"),
    "rules": ("rules_cmd", "rules"),
    "reduce": ("reduce_cmd", "reduce"),
    "convert": ("convert_cmd", "convert"),
}


def build_app(names=COMMANDS):
    """A Typer app with the commands ``names`` (default: all of :data:`COMMANDS`)."""
    from importlib import import_module

    import typer

    from .root import root

    new = typer.Typer(
        name="tweenkit",
        help="Resample glTF and USD rotation animations exactly, and report what it cost.",
        add_completion=False,
        no_args_is_help=True,
        pretty_exceptions_enable=False,
        context_settings={"help_option_names": ["-h", "--help"]},
    )
    new.callback()(root)
    for name in names:
        module, function = COMMANDS[name]
        new.command(name)(getattr(import_module(f"{__package__}.{module}"), function))
    return new


def __getattr__(name: str):
    """``app``, the whole command set, is built on first use (tests, ``--help``): a run of one
    command builds only that one (:func:`main`), without importing the other commands'
    modules or letting Typer build their click commands (a visible share of a short run)."""
    if name == "app":
        globals()["app"] = built = build_app()
        return built
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _dispatch(args: list[str]):
    """Run the command line ``args``: the plain form of ``resample`` without Typer
    (:mod:`.plain`); one command named first by an app of just that command (the same
    parsing, help and errors for it); anything else (--help, --version, a typo) by the
    whole app."""
    from .plain import parse

    params = parse(args)
    if params is not None:
        from .render import set_quiet
        from .resample_run import execute

        set_quiet(params["quiet"])
        return execute(params)
    cli = build_app([args[0]]) if args[0] in COMMANDS else __getattr__("app")
    return cli(args=args, prog_name="tweenkit", standalone_mode=False)


class _NeverRaised(Exception):
    """Stands for a Typer exception class while Typer is not imported (no Typer code ran)."""


def _typer(name: str):
    """Typer's exception class ``name`` when Typer has been imported, else :class:`_NeverRaised`
    (an ``except`` clause is evaluated only when an exception reaches it)."""
    typer = sys.modules.get("typer")
    return getattr(typer, name) if typer is not None else _NeverRaised


class Stopped(BaseException):
    """SIGINT, SIGTERM or SIGHUP arrived: unwinds the command (Typer would turn a KeyboardInterrupt
    into a plain exit code, and the transaction would not know), so every temporary is removed."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _stop(signum, frame):
    raise Stopped(signum)


@contextmanager
def _signals_stop():
    """SIGINT, SIGTERM and SIGHUP raise :class:`Stopped` while a command runs (main thread
    only); the previous handlers come back afterwards. A signal the caller ignores
    (``nohup``: SIGHUP) stays ignored."""
    import signal
    import threading

    names = [n for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)
             and signal.getsignal(getattr(signal, n)) is not signal.SIG_IGN]
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {n: signal.signal(getattr(signal, n), _stop) for n in names}
    try:
        yield
    finally:
        for n, handler in old.items():
            signal.signal(getattr(signal, n), handler)


def main(argv: Optional[List[str]] = None) -> int:
    """Run the CLI on ``argv`` (default ``sys.argv[1:]``); return the exit code.

    The error boundary: library errors and usage errors become one line on
    stderr and exit code 2, with no traceback. Everything a command writes is one
    transaction (:func:`tweenkit.io.files.atomic.transaction`): it lands only when the
    command returns; an error, SIGINT, SIGTERM or SIGHUP removes every temporary
    and leaves earlier files as they were (exit 130, 143, 129 for the signals).
    """
    from tweenkit.errors import TweenkitError, inputs
    from tweenkit.io.files.atomic import transaction

    from tweenkit.report.escape import terminal

    from .render import error, one_line, reason, set_quiet

    set_quiet(False)  # --quiet lasts one run (tests call main() again in one process)
    inputs(reset=True)  # so do the inputs an out-of-memory names
    args = list(sys.argv[1:] if argv is None else argv) or ["--help"]
    debug = os.environ.get("TWEENKIT_DEBUG", "") not in ("", "0")
    head = args[: args.index("--")] if "--" in args else args
    if "--debug" in head:  # anywhere before "--": main() takes it, Typer never sees it
        args.remove("--debug")
        debug = True
    try:
        with _signals_stop(), transaction():
            rv = _dispatch(args)
    except _typer("Exit") as exc:
        return int(getattr(exc, "exit_code", 0) or 0)
    except _typer("TyperException") as exc:  # click-style usage errors (Typer vendors click)
        ctx = getattr(exc, "ctx", None)
        where = ctx.command_path if ctx is not None else "tweenkit"
        text = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        error(text, prefix=where)
        return exits.USAGE
    except (_typer("Abort"), KeyboardInterrupt):
        print("tweenkit: aborted; nothing half-written was left", file=sys.stderr)
        return 130
    except Stopped as exc:
        import signal

        print(f"tweenkit: stopped by {signal.Signals(exc.signum).name}; nothing half-written was left", file=sys.stderr)
        return 128 + exc.signum
    except TweenkitError as exc:
        if debug:
            traceback.print_exc()
        error(exc)
        return exits.USAGE
    except MemoryError:
        files = ", ".join(inputs()) or "tweenkit"
        error(f"{files}: out of memory (the work on this input does not fit in this machine's memory; "
              "--max-samples lower than the default refuses such work before it starts)")
        return exits.USAGE
    except Exception as exc:  # noqa: BLE001 - a bug, not a bad input: one line, never a bare traceback
        if debug:
            traceback.print_exc()
        print(f"tweenkit: internal error: {type(exc).__name__}: {one_line(terminal(exc))} (a bug in tweenkit; "
              "--debug shows the traceback)", file=sys.stderr)
        return exits.USAGE
    if isinstance(rv, int) and rv == exits.FINDINGS:
        # after the command's own output, and never silenced by --quiet; a command that returned
        # a bare 1 (a bug) still leaves a line
        why = rv.reason if isinstance(rv, exits.Verdict) else "failed (the report says why)"
        reason(why, prefix=f"tweenkit {args[0]}" if args[0] in COMMANDS else "tweenkit")
    return int(rv) if isinstance(rv, int) else exits.OK


def run() -> None:
    """Console-script entry point.

    Before numpy is first imported: one OpenBLAS thread, unless the user chose
    otherwise. OpenBLAS starts its thread pool when numpy loads, and those
    threads cost CPU on every start; tweenkit's matrix products are stacked 4×4 ones
    that never reach BLAS threading (see the README, Performance). And
    glibc's malloc keeps freed blocks for reuse (:mod:`.malloc_tuning`)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from .malloc_tuning import tune_malloc

    tune_malloc()
    sys.exit(main())

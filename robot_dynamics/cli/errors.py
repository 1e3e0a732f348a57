"""The error contract of every ``robot-dynamics`` subcommand.

* A usage mistake (an unknown option, a bad value, a missing argument) prints **one line** on
  stderr, ``robot-dynamics derive: error: <what> (see robot-dynamics derive --help)``, and exits
  with status **2**: :class:`ArgumentParser` is argparse's parser with that ``error()``.
* A runtime failure (a model, bag or launch file that cannot be used, a file that cannot be
  written, a node that fails) prints **one line**, ``robot-dynamics <command>: error: <why>``, and
  exits with status **1**: :func:`one_line` folds a multi-line reason into one line, and the
  dispatcher (:mod:`robot_dynamics.cli.main`) turns any RobotDynamicsError or OSError that a
  subcommand lets through into that line.
* Output into a pipe that closes early (``robot-dynamics -h | head``) ends quietly (status 141,
  as for a process killed by SIGPIPE), without a BrokenPipeError traceback.
"""
from __future__ import annotations

import argparse
import os
import sys

USAGE_ERROR = 2
RUNTIME_ERROR = 1
BROKEN_PIPE = 141          # 128 + SIGPIPE, what a shell reports for `cat big | head`


def one_line(reason) -> str:
    """``reason`` (an exception or text) on one line: line breaks become '; '."""
    text = str(reason).strip() or type(reason).__name__
    return '; '.join(part.strip() for part in text.splitlines() if part.strip())


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose usage errors are one line on stderr and exit status 2."""

    def error(self, message):
        self.exit(USAGE_ERROR, f'{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n')


def usage_error(prog, message) -> int:
    """Print the one-line usage error of ``prog`` and return status 2 (for checks after parsing)."""
    print(f'{prog}: error: {one_line(message)} (see {prog} --help)', file=sys.stderr)
    return USAGE_ERROR


def runtime_error(prog, reason) -> int:
    """Print the one-line runtime error of ``prog`` and return status 1."""
    print(f'{prog}: error: {one_line(reason)}', file=sys.stderr)
    return RUNTIME_ERROR


def silence_stdout() -> None:
    """After a BrokenPipeError: point stdout at /dev/null so the interpreter's final flush does
    not raise again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass

"""The deltakins command: ik and fk, exit codes 0 / 1 / 2 per the contract."""
import os
import subprocess
import sys

import pytest
from hypothesis import example, given, settings, strategies as st
from support import ROOT

import deltakins as dk
from deltakins.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "deltakins", *args], capture_output=True,
                          text=True, cwd=ROOT)


def test_ik_prints_joint_angles(capsys):
    assert main(["ik", "0", "0", "-900"]) == 0
    values = [float(v) for v in capsys.readouterr().out.split()]
    assert values == pytest.approx(list(dk.Delta().inverse([0, 0, -900])), abs=1e-10)


def test_fk_prints_the_tool_point(capsys):
    assert main(["fk", "20", "20", "20", "--config", str(ROOT / "configs/sim.ini")]) == 0
    values = [float(v) for v in capsys.readouterr().out.split()]
    assert values == pytest.approx(list(dk.Delta().forward([20, 20, 20])), abs=1e-10)


def test_round_trip_through_the_command_line(capsys):
    main(["ik", "120", "-80", "-1000", "--elbow", "in"])
    t = capsys.readouterr().out.split()
    assert main(["fk", *t]) == 0
    xyz = [float(v) for v in capsys.readouterr().out.split()]
    assert xyz == pytest.approx([120, -80, -1000], abs=1e-8)


def test_unreachable_point_exits_1():
    proc = run("ik", "0", "0", "-3000")
    assert proc.returncode == 1 and proc.stdout == ""
    assert "outside the workspace" in proc.stderr and "chains 0, 1, 2" in proc.stderr


def test_unassemblable_joints_exit_1(tmp_path):
    cfg = tmp_path / "short.ini"  # forearms too short to close the loop at these angles
    cfg.write_text("[KINS]\nR = 100\nr = 30\nl1 = 100\nl2 = 120\n")
    proc = run("fk", "90", "-90", "0", "--config", str(cfg))
    assert proc.returncode == 1 and "cannot be assembled" in proc.stderr
    assert proc.stdout == ""


@pytest.mark.parametrize("args,words", [
    (["ik", "0", "zero", "-900"], "'zero' is not a number"),
    (["ik", "0", "0"], "required"),
    (["ik", "0", "0", "nan"], "not finite"),
    (["fk", "0", "0", "0", "--platform", "left"], "invalid choice"),
    (["bogus"], "invalid choice"),
    ([], "required"),
])
def test_usage_errors_exit_2(args, words):
    proc = run(*args)
    assert proc.returncode == 2 and words in proc.stderr and "Traceback" not in proc.stderr


def test_config_error_exits_2_with_file_and_line(tmp_path):
    bad = tmp_path / "bad.ini"
    bad.write_text("[KINS]\nR = 163.7\nr = oops\n")
    proc = run("ik", "0", "0", "-900", "--config", str(bad))
    assert proc.returncode == 2 and f"{bad}:3:" in proc.stderr and "Traceback" not in proc.stderr
    proc = run("ik", "0", "0", "-900", "--config", str(tmp_path / "nope.ini"))
    assert proc.returncode == 2 and "cannot read" in proc.stderr


def test_console_script_is_installed():
    import shutil
    exe = shutil.which("deltakins")
    if exe is None:
        pytest.skip("console script not on PATH (package not installed)")
    proc = subprocess.run([exe, "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.startswith("deltakins ")


@pytest.mark.parametrize("args", [
    ["run", "gcode/standard_cycle.ngc", "--trace", "/nonexistent-dir/t.csv"],
    ["run", "gcode/standard_cycle.ngc", "--config", "configs/parport.ini", "--vcd", "/nonexistent-dir/t.vcd"],
    ["workspace", "--coarse", "--json", "/nonexistent-dir/w.json"],
    ["simulate-measurements", "--poses", "20", "-o", "/nonexistent-dir/m.csv"],
])
def test_an_output_file_that_cannot_be_written_is_bad_input(args, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "/nonexistent-dir/" in err and "cannot write" in err and "Traceback" not in err


def _parsed_or_output(parser_factory, argv, capsys):
    """What parsing argv does: (namespace without func, None) or (exit code, output)."""
    try:
        ns = parser_factory().parse_args(argv)
    except SystemExit as exc:
        out = capsys.readouterr()
        return ("exit", exc.code, out.out, out.err)
    d = dict(vars(ns))
    func = d.pop("func", None)
    return ("ns", d, getattr(func, "__name__", None))


def test_the_command_list_is_the_parsers():
    from deltakins import cli
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    assert tuple(sub.choices) == cli.COMMANDS


@pytest.mark.parametrize("argv", [
    ["run", "x.ngc"], ["run", "x.ngc", "--vcd", "y.vcd", "--config", "c.ini", "--max-lines", "9"],
    ["run", "-h"], ["run", "--hel"], ["run"], ["run", "x.ngc", "--bogus"], ["run", "x", "y"],
    ["run", "x.ngc", "--max-lines", "-3"], ["ik", "0", "0", "-900"], ["ik", "0", "0", "-1e3"],
    ["ik", "-h"], ["fk", "1", "2"], ["canon", "-h"], ["check", "p.ngc", "--config", "c"],
    ["hal", "-h"], ["linuxcnc", "config", "-o", "d"], ["linuxcnc", "-h"], ["linuxcnc"],
    ["linuxcnc", "install", "-h"], ["workspace", "-h"], ["design", "-h"], ["calibrate", "-h"],
    ["simulate-measurements", "-h"], ["latency-test", "-h"], ["preview", "-h"],
    ["latency-test", "--seconds", "x"],
])
def test_one_subcommand_parser_parses_and_words_as_the_full_one(argv, capsys):
    """main parses with the named subcommand's parser alone: the same namespace, the
    same help, and every error worded by the full parser."""
    from deltakins import cli
    full = _parsed_or_output(cli.build_parser, argv, capsys)
    quick = _parsed_or_output(lambda: _MainParser(cli), argv, capsys)
    assert quick == full


class _MainParser:
    """main's parsing, as a parser (cli._parse)."""

    def __init__(self, cli):
        self.cli = cli

    def parse_args(self, argv):
        return self.cli._parse(argv)


def test_a_named_subcommand_builds_only_its_parser(monkeypatch):
    from deltakins import cli
    built = []
    real = cli._Parser.__init__

    def note(self, *args, **kwargs):
        built.append(kwargs.get("prog"))
        real(self, *args, **kwargs)
    monkeypatch.setattr(cli._Parser, "__init__", note)
    cli._parse(["run", "x.ngc", "--conf", "c.ini"])  # (an abbreviation: argparse's to read)
    assert len(built) == 2  # deltakins and deltakins run, not the other subcommands
    built.clear()
    cli._parse(["run", "x.ngc", "--config", "c.ini"])  # (read without argparse: .argv)
    assert built == []


@pytest.mark.parametrize("preset, numpy_first, expected", [
    (None, False, "1"),      # the command line's default: one BLAS thread
    ("3", False, "3"),       # the user's choice stands
    (None, True, "None"),    # numpy already in (a script calling main): too late, untouched
])
def test_the_command_line_runs_blas_on_one_thread_unless_told(preset, numpy_first, expected):
    import os
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    # the process's threads once numpy's BLAS has started its own (Linux's count)
    code = ("import os, sys\n" + ("import numpy\n" if numpy_first else "")
            + "from deltakins.cli import main\n"
            "main(['fk', '0', '0', '0'])\n"
            "threads = open('/proc/self/status').read().split('Threads:')[1].split()[0]\n"
            "print(os.environ.get('OPENBLAS_NUM_THREADS'), threads)\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    variable, threads = out.stdout.split()[-2:]
    assert variable == expected
    if expected == "1":
        assert threads == "1"  # no BLAS thread besides the main one


def test_the_command_leaves_its_start_up_and_its_end_out_of_the_collections(monkeypatch,
                                                                             capsys):
    """The command itself (main(), argv from sys.argv) starts with the collector off,
    freezes what start-up made once its command's module is in (the collector back on
    for the command's work), and freezes what is alive as it returns, so that Python's
    collection at exit skips it; a script calling main(argv) keeps its collector as it
    was, on or off."""
    import gc

    from deltakins.cli import kins

    seen = []
    monkeypatch.setattr(kins, "cmd_ik", lambda args, real=kins.cmd_ik:
                        seen.append((gc.isenabled(), gc.get_freeze_count() > 0)) or real(args))
    gc.unfreeze()
    try:
        gc.disable()
        assert main(["ik", "0", "0", "-900"]) == 0
        assert not gc.isenabled() and gc.get_freeze_count() == 0  # the script's, untouched
        gc.enable()
        as_script = capsys.readouterr().out
        monkeypatch.setattr(sys, "argv", ["deltakins", "ik", "0", "0", "-900"])
        assert main() == 0
        assert seen == [(False, False), (True, True)]  # the command ran collecting, after a freeze
        assert gc.isenabled() and gc.get_freeze_count() > 0
        assert capsys.readouterr().out == as_script != ""
    finally:
        gc.unfreeze()
        gc.enable()


def test_an_interrupt_says_which_outputs_it_kept_and_which_were_written(tmp_path):
    """What an interrupted command says of its outputs: kept as it was, not written, or,
    where the interrupt came once the command had put the output in place, written
    whole; a device written in place is the same device."""
    import argparse
    import os

    from deltakins.cli import _kept, _outputs

    kept, replaced, missing = tmp_path / "kept.json", tmp_path / "new.csv", tmp_path / "none.vcd"
    kept.write_text("old\n")
    replaced.write_text("old\n")
    args = argparse.Namespace(json=str(kept), trace=str(replaced), vcd=str(missing),
                              rrd=os.devnull)
    before = _outputs(args)
    part = tmp_path / ".new.csv.part"
    part.write_text("new, longer\n")
    os.replace(part, replaced)  # what Outputs.commit does
    with open(os.devnull, "w") as fh:
        fh.write("x")
    said = _kept(args, before)
    assert f"{kept} kept as it was" in said and f"{missing} not written" in said
    assert f"{replaced} written (complete" in said and f"{os.devnull} kept as it was" in said


WIDTH = ("import os, shutil, sys\n"
         "from deltakins.cli.parser import help_width\n"
         "print(help_width(), shutil.get_terminal_size().columns - 2)\n")


@pytest.mark.parametrize("columns", [None, "100", "abc", "-5", "0", " 90", "1"])
@pytest.mark.parametrize("tty", [False, True])
def test_the_help_width_is_argparse_s_own(columns, tty):
    """help_width works out what argparse gets from shutil (COLUMNS, else the terminal
    of stdout, else 80), without importing it: on a pipe and on a 57-column terminal."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    if columns is not None:
        env["COLUMNS"] = columns
    if not tty:
        out = subprocess.run([sys.executable, "-c", WIDTH], env=env, capture_output=True,
                             text=True, timeout=60).stdout
    else:
        parent, child = pty.openpty()
        fcntl.ioctl(child, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 57, 0, 0))
        p = subprocess.run([sys.executable, "-c", WIDTH], env=env, stdout=child,
                           stderr=subprocess.PIPE, timeout=60)
        os.close(child)
        out = os.read(parent, 1000).decode()
        os.close(parent)
        assert p.returncode == 0, p.stderr
    ours, shutils = out.split()
    assert ours == shutils
    if tty and columns in (None, "abc", "-5", "0"):
        assert ours == "55"  # (the terminal's, not the fallback's)


START_UP = ("import sys\n"
            "from deltakins.cli import main\n"
            "status = main({argv!r})\n"
            "print(status, *[m in sys.modules for m in ('argparse', 'gettext', 'locale', "
            "'shutil')])\n")


@pytest.mark.parametrize("argv, argparse_too", [
    (["run", "gcode/standard_cycle.ngc", "--config", "configs/sim.ini"], False),
    (["run", "gcode/standard_cycle.ngc", "--config=configs/parport.ini"], False),
    (["check", "gcode/standard_cycle.ngc"], False),
    (["run", "gcode/standard_cycle.ngc", "--conf", "configs/sim.ini"], True),
])
def test_an_everyday_command_line_starts_without_argparse(argv, argparse_too):
    """deltakins run and check, written out in full, are read without argparse (its
    gettext lookups and the locale module they import), and the virtual robot (a user
    component of both shipped configs) reads its empty arguments so too; where
    argparse reads the line (an abbreviation), its help width still needs no shutil
    (which brings zlib, bz2 and lzma): milliseconds of every start-up."""
    out = subprocess.run([sys.executable, "-S", "-c", START_UP.format(argv=argv)],
                         capture_output=True, text=True, timeout=120, cwd=ROOT,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-5:] == ["0", *[str(argparse_too)] * 3, "False"]


def _full(argv):
    """What the full parser makes of argv: its namespace's items, or how it exits."""
    import contextlib
    import io

    from deltakins import cli
    try:
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            return ("ns", vars(cli.build_parser().parse_args(argv)))
    except SystemExit as exc:
        return ("exit", exc.code)


WORDS = ["x.ngc", "y.ngc", "", "-", "--", "-x", "--config", "--config=", "--config=c.ini",
         "--config=-c", "c.ini", "--trace", "t.csv", "--vcd", "--vcd=v.vcd", "--rrd", "--viewer",
         "--viewer=1", "--realtime", "--max-lines", "--max-lines=0", "--max-lines=7", "3", "-3",
         "+4", "1_0", " 5", "--conf", "--help", "-h", "--max-lines=x", "a b", "-1e3", "--bogus"]


#: the options' usual words, most of a line's
USUAL = ["--config", "c.ini", "--trace", "t.csv", "--vcd", "v.vcd", "--viewer", "--realtime",
         "--max-lines", "7", "--rrd", "r.rrd", "--config=c.ini"]


@settings(max_examples=500, deadline=None)
@given(command=st.sampled_from(["run", "check"]),
       words=st.lists(st.one_of(st.sampled_from(USUAL), st.sampled_from(WORDS)), max_size=7),
       program=st.one_of(st.none(), st.integers(0, 7)))
@example(command="run", words=["--viewer=1"], program=0)
@example(command="run", words=["--config", "-c"], program=0)
@example(command="run", words=["--config", "-5"], program=0)
@example(command="run", words=["--max-lines=0"], program=0)
@example(command="run", words=["--max-lines", "1_0"], program=0)
@example(command="run", words=["-"], program=0)
@example(command="run", words=["--", "y.ngc"], program=None)
@example(command="run", words=["--config="], program=1)
@example(command="check", words=["--viewer"], program=0)
def test_the_direct_reading_is_the_full_parser_s(command, words, program):
    """.argv reads what it reads as argparse does (the same namespace, the same
    function), and leaves to argparse every line argparse would refuse or read
    otherwise."""
    from deltakins.cli.argv import direct
    if program is not None:  # (the program, somewhere among the options)
        words = words[:program] + ["x.ngc"] + words[program:]
    argv = [command, *words]
    found = direct(argv)
    if found is not None:
        assert _full(argv) == ("ns", vars(found))


def test_the_direct_reading_takes_the_options_build_parser_declares():
    """.argv's options of run and check are the subcommands' in build_parser: the same
    names, defaults, flags, and each value read by the same type."""
    import argparse

    from deltakins import cli
    from deltakins.cli.argv import SPECS
    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for command, (func, positional, valued, flags) in SPECS.items():
        actions = [a for a in sub.choices[command]._actions if a.dest != "help"]
        declared = {a.option_strings[-1] if a.option_strings else a.dest:
                    (a.dest, a.default, isinstance(a, argparse._StoreTrueAction), a.nargs)
                    for a in actions}
        ours = {positional: (positional, None, False, None),
                **{o: (o[2:].replace("-", "_"), None, False, None) for o in valued},
                **{f: (f[2:].replace("-", "_"), False, True, 0) for f in flags}}
        assert declared == ours, command
        assert sub.choices[command].get_default("func") is func
        for a in actions:  # each value read as argparse's type reads it
            if a.option_strings and a.option_strings[-1] in valued and a.type is not None:
                ours_read = valued[a.option_strings[-1]]
                for text in ["7", "0", "-2", "x", "1_0", " 5", "+4", "1e3"]:
                    try:
                        theirs = a.type(text)
                    except argparse.ArgumentTypeError:
                        theirs = None
                    assert ours_read(text) == theirs, (command, a.dest, text)

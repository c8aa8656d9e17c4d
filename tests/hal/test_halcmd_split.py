"""halcmd's word splitting: the fast path for plain lines gives shlex's words exactly
(shlex.split(text, comments=True) is the reference), on adversarial lines too."""
import random
import shlex

import pytest

from deltakins.hal import halcmd
from deltakins.hal.halcmd import split_words


def reference(text):
    try:
        return shlex.split(text, comments=True)
    except ValueError as exc:
        return ("ValueError", str(exc))


def ours(text):
    try:
        return split_words(text)
    except ValueError as exc:
        return ("ValueError", str(exc))


ADVERSARIAL = [
    "", " ", "\t\t", "\r", "\n", "net a b => c",
    "setp stepgen.0.maxaccel [JOINT_0]STEPGEN_MAXACCEL",
    "  loadrt   threads name1=t period1=1000  \r",
    "net x # a comment", "#only a comment", "net x#y z", "a#b",
    "loadrt hal_parport cfg=\"0x378 out\"", "echo 'single quoted' word", "echo \"un",
    "echo 'un", "echo back\\slash", "echo trailing\\", "echo \\#not-a-comment",
    "a\x0bb", "a\x0cb", "a\x1cb", "a\x1fb", "a\x85b", "a\xa0b", "a\u2003b", "a\u3000b",
    "a\u2028b", "setp π 3.14", "net ünïcödé a => b", "net 信号 a => b", "a\x00b",
    "net " + "x" * 100_000 + " y", ("w " * 20_000).strip(), "tab\tseparated\twords",
    "mixed \t \r spaces", "a'b'c", 'a"b"c', "''", '""', "a\\ b", "\\", "#", "'#'",
]


@pytest.mark.parametrize("text", ADVERSARIAL, ids=range(len(ADVERSARIAL)))
def test_adversarial_lines_split_as_shlex_splits_them(text):
    assert ours(text) == reference(text)


def test_random_lines_split_as_shlex_splits_them():
    rng = random.Random(1234)
    alphabet = list("ab09_.-=>[]$ \t\r") + ["'", '"', "\\", "#", "\x0b", "\x0c", "\x1c", "\x85",
                                           "\xa0", "\u2003", "\u3000", "é", "信", "\x00"]
    plain = 0
    for _ in range(5000):
        # most lines plain (the fast path), the rest with one rare character or more
        weights = [30] * 15 + [1] * (len(alphabet) - 15)
        text = "".join(rng.choices(alphabet, weights, k=rng.randrange(0, 40)))
        plain += halcmd._NOT_PLAIN.search(text) is None
        assert ours(text) == reference(text), repr(text)
    assert 1000 < plain < 4900  # both paths were taken, many times


def test_plain_lines_do_not_go_through_shlex(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("shlex used for a plain line")
    monkeypatch.setattr(halcmd.shlex, "split", refuse)
    assert split_words("net j0-step stepgen.0.step => parport.0.pin-03-out") == [
        "net", "j0-step", "stepgen.0.step", "=>", "parport.0.pin-03-out"]
    with pytest.raises(AssertionError):
        split_words("echo 'quoted'")

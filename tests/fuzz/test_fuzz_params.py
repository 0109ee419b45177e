"""Fuzzed parameter files: `flecsph check` never shows a traceback, refuses bad input on one
line per problem (with file:line where the offending key is in the file) and accepts every
file that is valid by construction.

Seeded (``random.Random(SEED)``): the mutants are the same on every run.  Each seed file is
an example (``examples/*.par``) or one of FleCSPH's own files (``tests/data/flecsph/*.par``,
checked with ``--set dimension=D --set generator=KIND`` as FleCSPH picks those by program).

Every mutant has an expectation:

- ``valid``: the mutation cannot change the meaning (comments with odd characters, form
  feeds, VT, U+2028 in a comment, blanks, a BOM, CRLF line ends, spaces around ``=``):
  the file must be accepted;
- ``invalid``: clearly wrong (a number replaced by inf, nan, 1e-320, 1e308, a word, a
  control character, a NUL; an unknown key; a line without ``=``; a native key given twice;
  a bad output prefix): it must be refused, and the message must name ``file:line`` of the
  mutated line;
- ``either``: may be valid or not (0, -1, a deleted key): only the form of the answer is
  checked.

Run as a script (``python tests/fuzz/test_fuzz_params.py [N]``) it prints the counts; the
issue's "before" counts were measured so on the code before the hardening.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import random
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SEED = 20261217
#: FleCSPH files: (name, dimension, generator)
FLECSPH_FILES = {"sodtube.par": (1, "sodtube"), "kh.par": (2, "kelvin_helmholtz"),
                 "sedov.par": (2, "sedov"), "noh.par": (2, "noh"), "rt.par": (2, "rayleigh_taylor")}

NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
BAD_NUMBERS = ["inf", "-inf", "nan", "NaN", "+inf", "1e-320", "1e308", "-1e308", "1e400",
               "4.9e-324", "infinity", "abc", "1.0.0", "0x10", "1e", "--1", "1,5"]
CONTROL = ["\x00", "\x01", "\x07", "\x1b[31m", "\x7f", "a\x00b"]
# characters that are no line break in a FleCSPH file (it splits on '\n' only)
ODD_IN_COMMENT = ["\f", "\v", "\u2028", "\u2029", "\x85", "\x1c", "\x1d", "\x1e", "\r",
                  "é", "∇·v", "\t", "\u00a0", "# ## #"]
BAD_PREFIXES = ["", ".", "..", "out/", "out/.", "out/..", "a" * 300, "d/" * 600 + "x",
                "x\x00y", "x\x01y", "x\x1b[2Jy", "/"]


@dataclass
class Mutant:
    name: str
    text: str
    args: list
    expect: str  # valid / invalid / either
    line: int | None  # the 1-based line the mutation is on (invalid: must be named)
    what: str


def _seeds():
    out = []
    for path in sorted((ROOT / "examples").glob("*.par")):
        out.append((path.name, path.read_text(encoding="utf-8"), []))
    for path in sorted((ROOT / "tests" / "data" / "flecsph").glob("*.par")):
        dim, gen = FLECSPH_FILES[path.name]
        out.append((path.name, path.read_text(encoding="utf-8"),
                    ["--set", f"dimension={dim}", "--set", f"generator={gen}"]))
    return out


def _assignments(lines):
    """(index, key, value) of every ``key = value`` line (comment stripped)."""
    out = []
    for i, raw in enumerate(lines):
        body = raw.split("#", 1)[0]
        if "=" not in body:
            continue
        key, value = body.split("=", 1)
        key, value = key.strip(), value.strip()
        if key:
            out.append((i, key, value))
    return out


def _set_value(lines, i, key, value):
    lines = list(lines)
    lead = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
    lines[i] = f"{lead}{key} = {value}"
    return lines


PREFIX_KEYS = ("output.prefix", "output_h5data_prefix", "output.initial_data_prefix",
               "initial_data_prefix")
FLECSPH_REPEATABLE = None  # filled lazily from flecsph.core.config.FLECSPH_KEYS


def _mutate(rng: random.Random, name: str, text: str, args: list, k: int) -> Mutant:
    global FLECSPH_REPEATABLE
    if FLECSPH_REPEATABLE is None:
        from flecsph.core.config import FLECSPH_KEYS

        FLECSPH_REPEATABLE = set(FLECSPH_KEYS)
    lines = text.split("\n")
    assigns = _assignments(lines)
    numeric = [a for a in assigns if NUMBER.match(a[2].strip("\"'"))]
    kind = rng.choice(["bad_number", "bad_number", "bad_number", "control", "huge_int", "empty",
                       "zero", "negative", "unknown_key", "truncate", "duplicate", "delete",
                       "comment", "comment", "blank", "bom", "crlf", "spaces", "prefix",
                       "string_for_number"])
    tag = f"{name}#{k}:{kind}"
    if kind == "bad_number" and numeric:
        i, key, _ = rng.choice(numeric)
        v = rng.choice(BAD_NUMBERS)
        return Mutant(tag, "\n".join(_set_value(lines, i, key, v)), args, "invalid", i + 1, f"{key} = {v}")
    if kind == "string_for_number" and numeric:
        i, key, _ = rng.choice(numeric)
        v = rng.choice(["yes", "none_of_these", "'1.0'x", "[1, 2]", "1 2"])
        expect = "either" if v == "yes" else "invalid"
        return Mutant(tag, "\n".join(_set_value(lines, i, key, v)), args, expect, i + 1, f"{key} = {v}")
    if kind == "control" and assigns:
        i, key, value = rng.choice(assigns)
        c = rng.choice(CONTROL)
        v = value.strip("\"'") + c if rng.random() < 0.5 else c + value.strip("\"'")
        return Mutant(tag, "\n".join(_set_value(lines, i, key, repr(v)[1:-1] if False else v)),
                      args, "invalid", i + 1, f"{key} = {v!r}")
    if kind == "huge_int" and numeric:
        i, key, _ = rng.choice(numeric)
        # beyond float64 (inf) or int64: invalid; 1e30 may be a legal huge value (then it
        # must pass the sanity check of the accepted configuration)
        v = rng.choice(["9" * 400, "-" + "9" * 400, "1" + "0" * 30, "1e30"])
        expect = "invalid" if len(v) > 100 else "either"
        return Mutant(tag, "\n".join(_set_value(lines, i, key, v)), args, expect, i + 1, f"{key} = {v}")
    if kind == "empty" and assigns:
        i, key, _ = rng.choice(assigns)
        v = rng.choice(["", "''", '""'])
        return Mutant(tag, "\n".join(_set_value(lines, i, key, v)), args, "invalid", i + 1, f"{key} = {v!r}")
    if kind in ("zero", "negative") and numeric:
        i, key, _ = rng.choice(numeric)
        v = "0" if kind == "zero" else rng.choice(["-1", "-0.5", "-1e-300"])
        return Mutant(tag, "\n".join(_set_value(lines, i, key, v)), args, "either", i + 1, f"{key} = {v}")
    if kind == "unknown_key":
        i = rng.randrange(len(lines) + 1)
        key = rng.choice(["sph.etta", "timee.final_time", "output.prefixx", "eos.gamme", "nonsense",
                          "generator.no_such_option", "kernel.no_option"])
        new = lines[:i] + [f"{key} = 1"] + lines[i:]
        return Mutant(tag, "\n".join(new), args, "invalid", i + 1, f"{key} = 1")
    if kind == "truncate" and assigns:
        i, key, _ = rng.choice(assigns)
        new = list(lines)
        new[i] = new[i].split("=", 1)[0].rstrip()
        if not new[i].strip():
            new[i] = key
        return Mutant(tag, "\n".join(new), args, "invalid", i + 1, f"{key} truncated")
    if kind == "duplicate" and assigns:
        i, key, value = rng.choice(assigns)
        j = rng.randrange(i + 1, len(lines) + 1)
        new = lines[:j] + [f"{key} = {value}"] + lines[j:]
        expect = "either" if key in FLECSPH_REPEATABLE else "invalid"
        return Mutant(tag, "\n".join(new), args, expect, j + 1, f"{key} repeated")
    if kind == "delete" and assigns:
        i, key, _ = rng.choice(assigns)
        new = lines[:i] + lines[i + 1:]
        return Mutant(tag, "\n".join(new), args, "either", None, f"{key} deleted")
    if kind == "comment":
        new = list(lines)
        odd = "".join(rng.choice(ODD_IN_COMMENT) for _ in range(rng.randint(1, 3)))
        i = rng.randrange(len(new))
        if rng.random() < 0.5 or "#" in new[i] or not new[i].strip():
            new[i] = new[i] + f"  # note{odd}key = 1{odd}"
        else:
            new.insert(i, f"# {odd} comment {odd} sph.eta = nan")
        return Mutant(tag, "\n".join(new), args, "valid", None, f"comment with {odd!r}")
    if kind == "blank":
        new = list(lines)
        i = rng.randrange(len(new) + 1)
        new.insert(i, rng.choice(["", "   ", "\t", "#", "  #  "]))
        return Mutant(tag, "\n".join(new), args, "valid", None, "blank line")
    if kind == "bom":
        return Mutant(tag, "\ufeff" + text, args, "valid", None, "UTF-8 BOM")
    if kind == "crlf":
        return Mutant(tag, text.replace("\n", "\r\n"), args, "valid", None, "CRLF")
    if kind == "spaces" and assigns:
        new = list(lines)
        for i, key, value in assigns:
            if rng.random() < 0.5:
                new[i] = f"{rng.choice(['', ' ', chr(9)])}{key}{rng.choice(['', ' ', '   '])}={rng.choice(['', ' ', chr(9)])}{value}{rng.choice(['', '  '])}"
        return Mutant(tag, "\n".join(new), args, "valid", None, "spaces around '='")
    if kind == "prefix":
        v = rng.choice(BAD_PREFIXES)
        key = "output.prefix"
        present = [a for a in assigns if a[1] in PREFIX_KEYS[:2]]
        if present:
            i, key, _ = present[0]
            new = _set_value(lines, i, key, v)
            line = i + 1
        else:
            new = lines + [f"{key} = {v}"]
            line = len(new)
        return Mutant(tag, "\n".join(new), args, "invalid", line, f"{key} = {v!r}")
    return Mutant(tag + "(unchanged)", text, args, "valid", None, "unchanged")


def mutants(n_per_seed: int):
    rng = random.Random(SEED)
    out = []
    for name, text, args in _seeds():
        for k in range(n_per_seed):
            out.append(_mutate(rng, name, text, args, k))
    return out


@dataclass
class Outcome:
    mutant: Mutant
    code: object
    out: str
    err: str
    exception: str | None


def run_check(m: Mutant, folder: Path) -> Outcome:
    from flecsph.drivers.cli import main

    path = folder / "fuzz.par"
    path.write_bytes(m.text.encode("utf-8", "surrogatepass"))
    out, err = io.StringIO(), io.StringIO()
    exc = None
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(["check", str(path), *m.args])
            except SystemExit as e:
                code = e.code
    except BaseException as e:  # noqa: BLE001 - the point of the test
        import traceback

        code, exc = None, "".join(traceback.format_exception(e))
    finally:
        os.chdir(cwd)
    return Outcome(m, code, out.getvalue(), err.getvalue(), exc)


def _sane_dump(out: str) -> list[str]:
    """Numbers of an accepted configuration that no run can use."""
    bad = []
    for line in out.splitlines():
        if line.startswith("#") or "=" not in line:
            continue
        key, value = (s.strip() for s in line.split("=", 1))
        try:
            x = float(value)
        except ValueError:
            continue
        if not math.isfinite(x) or abs(x) > 1e100 or 0 < abs(x) < 1e-100 or \
                (NUMBER.match(value) and "." not in value and "e" not in value.lower() and abs(int(value)) >= 2**63):
            bad.append(f"{key} = {value}")
    return bad


def judge(o: Outcome, path: str) -> list[str]:
    """Problems with one outcome (empty: as it should be)."""
    m = o.mutant
    problems = []
    if o.exception is not None:
        problems.append("exception escaped: " + o.exception.strip().splitlines()[-1])
        return problems
    text = o.out + o.err
    if "Traceback" in text:
        problems.append("traceback in output")
    if o.code not in (0, 2):
        problems.append(f"exit code {o.code!r}")
    # lines end at "\n" only: a message that holds U+2028 is still one line
    lines = [ln for ln in o.err.split("\n") if ln and not ln.startswith("flecsph: warning:")]
    # a FleCSPH key that the selected generator does not use is ignored with a warning
    # naming its line: whatever its value, accepting the file is right
    ignored = m.line is not None and any(
        ln.startswith("flecsph: warning:") and f"{path}:{m.line}:" in ln and "ignored" in ln
        for ln in o.err.split("\n"))
    # ... and so is the first of a repeated key, whose later line wins (as in FleCSPH)
    ignored = ignored or (m.line is not None and any(
        ln.startswith("flecsph: warning:") and f"repeats {path}:{m.line};" in ln
        for ln in o.err.split("\n")))
    if o.code == 0:
        if m.expect == "invalid" and not ignored:
            problems.append("invalid-accepted")
        bad = _sane_dump(o.out)
        if bad:
            problems.append("accepted insane values: " + ", ".join(bad))
        if lines:
            problems.append(f"exit 0 with error output {lines[:2]!r}")
    elif o.code == 2:
        if m.expect == "valid":
            problems.append("valid-refused: " + (lines[0] if lines else ""))
        if not lines or not all(ln.startswith("flecsph: error:") for ln in lines):
            problems.append(f"refusal not one 'flecsph: error:' line per problem: {o.err!r:.300}")
        if m.expect == "invalid" and m.line is not None and f"{path}:{m.line}" not in o.err:
            problems.append(f"refusal does not name {path}:{m.line}: {o.err.strip()[:200]!r}")
    return problems


def fuzz(n_per_seed: int, folder: Path):
    import warnings

    results = []
    path = str(folder / "fuzz.par")
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # the CLI prints them (flecsph: warning: ...)
        for m in mutants(n_per_seed):
            o = run_check(m, folder)
            results.append((o, judge(o, path)))
    return results


def summary(results) -> dict:
    count = {"files": len(results), "accepted": 0, "refused": 0, "exceptions": 0,
             "tracebacks": 0, "invalid_accepted": 0, "valid_refused": 0, "bad_format": 0,
             "no_file_line": 0, "insane_accepted": 0}
    count["bad_accepted"] = sum(1 for _, probs in results
                                if any(p.startswith(("invalid-accepted", "accepted insane")) for p in probs))
    for o, probs in results:
        count["accepted" if o.code == 0 else "refused"] += 1
        for p in probs:
            if p.startswith("exception"):
                count["exceptions"] += 1
            elif p.startswith("traceback"):
                count["tracebacks"] += 1
            elif p.startswith("invalid-accepted"):
                count["invalid_accepted"] += 1
            elif p.startswith("valid-refused"):
                count["valid_refused"] += 1
            elif p.startswith("refusal not"):
                count["bad_format"] += 1
            elif p.startswith("refusal does not name"):
                count["no_file_line"] += 1
            elif p.startswith("accepted insane"):
                count["insane_accepted"] += 1
            elif p.startswith("exit"):
                count["bad_exit"] = count.get("bad_exit", 0) + 1
    return count


# 14 seed files x 22 mutants = 308 files, ~10 s
N_PER_SEED = 22


def test_fuzzed_parameter_files(tmp_path):
    results = fuzz(N_PER_SEED, tmp_path)
    assert len(results) >= 300
    failures = [f"{o.mutant.name} ({o.mutant.what}): {'; '.join(p)}" for o, p in results if p]
    assert not failures, f"{len(failures)} of {len(results)}:\n" + "\n".join(failures[:40])
    # the mix really has both kinds, and the refusals really are refusals
    kinds = {o.mutant.expect for o, _ in results}
    assert kinds == {"valid", "invalid", "either"}
    # (an invalid value of a FleCSPH key the generator does not use is ignored with a
    # warning naming its line: accepted, and judge() allows exactly that)
    refused = sum(o.code == 2 for o, _ in results if o.mutant.expect == "invalid")
    assert refused >= 150 and sum(o.code == 0 for o, _ in results if o.mutant.expect == "valid") >= 50


@pytest.mark.slow
def test_fuzzed_parameter_files_many(tmp_path):
    results = fuzz(100, tmp_path)
    failures = [f"{o.mutant.name} ({o.mutant.what}): {'; '.join(p)}" for o, p in results if p]
    assert not failures, f"{len(failures)} of {len(results)}:\n" + "\n".join(failures[:40])


if __name__ == "__main__":  # python tests/fuzz/test_fuzz_params.py [N per seed] [-v]
    import tempfile

    n = int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else N_PER_SEED
    with tempfile.TemporaryDirectory() as d:
        res = fuzz(n, Path(d))
    print(summary(res))
    if "-v" in sys.argv:
        for o, p in res:
            if p:
                print(f"{o.mutant.name} ({o.mutant.what!r}): {'; '.join(p)}")

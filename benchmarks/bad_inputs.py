"""Bad inputs everywhere (issue 9, item 4): every file aerobat reads, broken in every way.

Builds small valid inputs (``tests/bad_input_cases.py``: a 1 s World flight log, a
synthetic flip log, the default crude model as JSON, a learned trajectory, a
demonstrations folder, an experiment's metrics.json), derives each bad input of the
catalogue from them in its own temporary folder, runs the ``aerobat`` command that reads
it in-process (``aerobat.cli.main``; configs without a command-line reader through their
``from_dict``) and records the exit code, the one-line message and whether anything was
written. A case is rejected cleanly if: exit 2 (configs: a ValueError), exactly one line
on stderr, the line names the file (or field), nothing under the case's folder was
created or changed, nothing was evaluated.

    python benchmarks/bad_inputs.py [--markdown PATH] [--quick]

Prints one line per case, then a JSON object as the last line: ``tried``,
``rejected_cleanly``, ``failures`` (input names), ``seconds``, ``kinds`` (cases per file
type). ``--markdown PATH`` writes the table (input | what is wrong | command | exit |
message). ``--quick``: the first case of each file type only.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import bad_input_cases as B  # noqa: E402


def _cell(s) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def markdown(rows: list[dict]) -> str:
    """The Markdown table of the records."""
    lines = ["| input | what is wrong | command | exit | message |", "|---|---|---|---|---|"]
    for r in rows:
        mark = "" if r["ok"] else " **(not clean)**"
        lines.append(f"| `{_cell(r['input'])}` ({r['kind']}) | {_cell(r['what'])} | "
                     f"`{_cell(r['command'])}` | {r['exit']}{mark} | {_cell(r['message'])} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--markdown", metavar="PATH", default=None,
                    help="write the Markdown table here (default: not written)")
    ap.add_argument("--quick", action="store_true", help="one case per file type")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    cases = B.CASES
    if args.quick:
        seen: set[str] = set()
        cases = tuple(c for c in cases if not (c.kind in seen or seen.add(c.kind)))
    rows = []
    with tempfile.TemporaryDirectory(prefix="aerobat-bad-inputs-") as tmp:
        valid = B.build_valid(Path(tmp) / "valid")
        for c in cases:
            r = B.run_case(c, valid, Path(tmp) / "cases")
            rows.append(r)
            print(f"{'ok  ' if r['ok'] else 'FAIL'} {r['input']:<28} exit {r['exit']!s:<10} "
                  f"{r['message'][:100]}")
    if args.markdown:
        from aerobat.io_utils import atomic_write_text

        atomic_write_text(args.markdown, markdown(rows))
    kinds: dict[str, int] = {}
    for r in rows:
        kinds[r["kind"]] = kinds.get(r["kind"], 0) + 1
    fails = [r["input"] for r in rows if not r["ok"]]
    print(json.dumps({"tried": len(rows), "rejected_cleanly": len(rows) - len(fails),
                      "failures": fails, "kinds": kinds,
                      "seconds": round(time.perf_counter() - t0, 2)}))
    return 0 if not fails else 1


if __name__ == "__main__":
    sys.exit(main())

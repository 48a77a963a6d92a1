"""Mutation score from mutmut's results (run `make mutation` first): killed and timed-out
mutants over all, per module and per scope of the goal (`ecu/`, `dbc/e2e.py`, `dbc/secoc.py`),
and every survivor either matched to a listed equivalent mutant (`bench/mutation_equivalents
.toml`, each with its reason) or printed as unexplained. Exit 1 if any survivor is unexplained.

    python bench/mutation_score.py [--out FILE]   (reads `mutmut results` and `mutmut show`;
                                                   --out also writes the tables to FILE)
"""

import collections
import io
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

EQUIVALENTS = Path(__file__).with_name("mutation_equivalents.toml")
_HEAD = ("| {} | mutants | killed | survived | of which listed equivalent | score |\n"
         "|---|---|---|---|---|---|")
SCOPES = {"ecu/": "ecu.", "dbc/e2e.py": "dbc.e2e", "dbc/secoc.py": "dbc.secoc"}


def main() -> int:
    out_file = sys.argv[sys.argv.index("--out") + 1] if "--out" in sys.argv else None
    page = io.StringIO()
    code = _report(page)
    sys.stdout.write(page.getvalue())
    if out_file and code == 0:
        from hil.studies.provenance import header

        lines = header("Mutation score of the ECU core and the bus checks",
                       "make mutation") + [page.getvalue()]
        text = "\n".join(lines).replace("(`make docs`)", "(`make mutation`)")
        Path(out_file).write_text(text, encoding="utf-8")
    return code


def _report(page: io.StringIO) -> int:
    mutmut = shutil.which("mutmut") or "mutmut"
    out = subprocess.run([mutmut, "results", "--all", "true"], capture_output=True, text=True,
                         check=False).stdout
    counts: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    survivors: list[str] = []
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(":")
        if sep:
            counts[name.split(".x")[0]][status.strip()] += 1
            if status.strip() in ("survived", "no tests"):
                survivors.append(name)
    if not counts:
        print("no mutmut results here: run `make mutation` first", file=sys.stderr)
        return 1
    unchecked = sum(c["not checked"] for c in counts.values())
    if unchecked:
        print(f"{unchecked} mutants not checked since the code or the tests changed: run "
              "`make mutation` first", file=sys.stderr)
        return 1
    equivalent, unexplained = _classify(mutmut, survivors)
    print(_HEAD.format("scope"), file=page)
    for scope, prefix in SCOPES.items():
        c: collections.Counter[str] = collections.Counter()
        for module, mc in counts.items():
            if module.startswith(prefix):
                c.update(mc)
        listed = sum(1 for n in equivalent if n.startswith(prefix))
        _row(scope, c, listed, page)
    print(file=page)
    print(_HEAD.format("module"), file=page)
    total: collections.Counter[str] = collections.Counter()
    for module, c in sorted(counts.items()):
        total.update(c)
        _row(module, c, sum(1 for n in equivalent if n.split(".x")[0] == module), page)
    _row("total", total, len(equivalent), page)
    if unexplained:
        print(f"\n{len(unexplained)} surviving mutants are neither killed nor listed in "
              f"{EQUIVALENTS.name}:", file=sys.stderr)
        for name, diff in unexplained:
            print(f"  {name}: {diff}", file=sys.stderr)
        return 1
    return 0


def _classify(mutmut: str, survivors: list[str]) -> tuple[list[str], list[tuple[str, str]]]:
    """Survivors whose mutated line matches a listed equivalent, and the others."""
    listed = tomllib.loads(EQUIVALENTS.read_text(encoding="utf-8"))["equivalent"]
    equivalent, unexplained = [], []
    for name in survivors:
        function = name.split("__mutmut_")[0]
        shown = subprocess.run([mutmut, "show", name], capture_output=True, text=True,
                               check=False).stdout
        added = " ".join(ln[1:].strip() for ln in shown.splitlines()
                         if ln.startswith("+") and not ln.startswith("+++"))
        if any(e["function"] == function and e["mutation"] in added for e in listed):
            equivalent.append(name)
        else:
            unexplained.append((name, added))
    return equivalent, unexplained


def _row(name: str, c: collections.Counter[str], listed: int, page: io.StringIO) -> None:
    n, killed = sum(c.values()), c["killed"] + c["timeout"]
    not_killed = c["survived"] + c["no tests"]
    print(f"| {name} | {n} | {killed} | {not_killed} | {listed} | "
          f"{100 * killed / n:.1f} % |", file=page)


if __name__ == "__main__":
    sys.exit(main())

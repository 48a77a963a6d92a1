"""Per-file mutation score from mutmut's results (run `make mutation` first): killed and
timed-out mutants over all, per module, as a Markdown table.

    python bench/mutation_score.py        (reads `mutmut results --all true`)
"""

import collections
import shutil
import subprocess
import sys


def main() -> int:
    mutmut = shutil.which("mutmut") or "mutmut"
    out = subprocess.run([mutmut, "results", "--all", "true"], capture_output=True, text=True,
                         check=False).stdout
    counts: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(":")
        if sep:
            counts[name.split(".x")[0]][status.strip()] += 1
    if not counts:
        print("no mutmut results here: run `make mutation` first", file=sys.stderr)
        return 1
    total: collections.Counter[str] = collections.Counter()
    print("| module | mutants | killed | survived | no tests | score |")
    print("|---|---|---|---|---|---|")
    for module, c in sorted(counts.items()):
        total.update(c)
        _row(module, c)
    _row("total", total)
    return 0


def _row(name: str, c: collections.Counter[str]) -> None:
    n, killed = sum(c.values()), c["killed"] + c["timeout"]
    print(f"| {name} | {n} | {killed} | {c['survived']} | {c['no tests']} | "
          f"{100 * killed / n:.1f} % |")


if __name__ == "__main__":
    sys.exit(main())

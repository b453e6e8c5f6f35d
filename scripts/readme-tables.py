#!/usr/bin/env python3
"""Pastes the tables of `frameless bench` reports into README.md; nothing in them is typed.

  scripts/readme-tables.py quick DIR/report.md
      the tables of a `--suite quick` report, between the line that starts with
      'From a `quick` run' and the line that starts with 'At equal sample budgets';
  scripts/readme-tables.py thesis [DIR]
      every experiment that scripts/thesis-suite has finished in DIR (default docs/thesis),
      each with the command, commit and device of its run.txt, plots linked from DIR,
      between the markers '<!-- thesis tables -->' and '<!-- end of thesis tables -->'."""
import os
import re
import sys

EXPERIMENTS = ["phases", "distributions", "ratios", "adaptation", "equal_budget", "pareto", "workgroups", "effects", "filters", "quality"]


def sections(report, titles=None, plots=None):
    """The report's '## ' sections (those starting with one of `titles`, or all), headings
    made '#### '; plots are dropped, or linked from the folder `plots`."""
    parts = [p for p in re.split(r"\n(?=## )", report) if p.startswith("## ")]
    if titles is not None:
        parts = [next(p for p in parts if p.startswith(t)) for t in titles]
    out = []
    for part in parts:
        if plots is None:
            part = re.sub(r"\n*!\[[^\]]*\]\([^)]*\)\n*", "\n\n", part)
        else:
            part = re.sub(r"!\[([^\]]*)\]\(([^)/]*)\)", lambda m: f"![{m.group(1)}]({plots}/{m.group(2)})", part)
        out.append("#" * 2 + part.strip())
    return "\n\n".join(out)


def replace_between(readme, head, tail, body):
    i = readme.index(head)
    j = readme.index(tail, i)
    return readme[:i] + head + body + readme[j:]


def quick(path):
    readme = open("README.md").read()
    titles = ["## Sampling distributions and SIMD utilisation", "## Image quality over time", "## Tree adaptation", "## Framed against frameless", "## What accuracy costs"]
    head = readme.index("From a `quick` run")
    head = readme.index("\n\n", head) + 1
    tail = readme.index("At equal sample budgets")
    body = "\n" + sections(open(path).read(), titles) + "\n\n"
    open("README.md", "w").write(readme[:head] + body + readme[tail:])


def thesis(folder):
    blocks = []
    for experiment in EXPERIMENTS:
        d = os.path.join(folder, experiment)
        if not os.path.exists(os.path.join(d, "report.md")):
            continue
        run = dict(line.split(": ", 1) for line in open(os.path.join(d, "run.txt")).read().splitlines() if ": " in line)
        report = open(os.path.join(d, "report.md")).read()
        header = f"`{run['command'].strip()}` (commit {run['commit']}, {run['device']}, started {run['started']}, took {run['duration']}{'; ' + run['parts'] if 'parts' in run else ''}; all files in [{d}]({d})):"
        blocks.append(header + "\n\n" + sections(report, plots=d))
    missing = [e for e in EXPERIMENTS if not os.path.exists(os.path.join(folder, e, "report.md"))]
    if missing:
        blocks.append("Not run yet at the thesis' size: " + ", ".join(missing) + ".")
    readme = open("README.md").read()
    body = "\n\n" + "\n\n".join(blocks) + "\n\n"
    open("README.md", "w").write(replace_between(readme, "<!-- thesis tables -->", "<!-- end of thesis tables -->", body))


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "quick":
        quick(sys.argv[2])
    elif len(sys.argv) >= 2 and sys.argv[1] == "thesis":
        thesis(sys.argv[2] if len(sys.argv) > 2 else "docs/thesis")
    else:
        sys.exit(__doc__)

#!/usr/bin/env python3
"""Copies the tables of a `frameless bench --suite quick` report into README.md, between the
line that starts with 'From a `quick` run' and the line that starts with 'At equal sample
budgets'. Usage: scripts/readme-quick-tables.py DIR/report.md"""
import re
import sys

report = open(sys.argv[1]).read()
readme = open("README.md").read()


def section(title):
    i = report.index(title)
    j = report.find("\n## ", i + 3)
    text = report[i : j if j > 0 else len(report)].strip()
    text = re.sub(r"\n*!\[[^\]]*\]\([^)]*\)\n*", "\n\n", text)
    return text.replace("## ", "#### ").strip()


titles = ["## Sampling distributions and SIMD utilisation", "## Image quality over time", "## Tree adaptation", "## Framed against frameless", "## What accuracy costs"]
head = readme.index("From a `quick` run")
head = readme.index("\n\n", head) + 1
tail = readme.index("At equal sample budgets")
body = "\n" + "\n\n".join(section(t) for t in titles) + "\n\n"
open("README.md", "w").write(readme[:head] + body + readme[tail:])

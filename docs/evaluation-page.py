#!/usr/bin/env python3
"""Fills the tables of EVALUATION.md from the committed results (docs/make-evaluation.sh runs
it last): between `<!-- summary:NAME -->` and `<!-- /summary -->` the table of
docs/evaluation/NAME/summary.md (its heading line and legend left out), and between
`<!-- sensitivity -->` and `<!-- /sensitivity -->` the median EDT of every sweep under
docs/evaluation/sensitivity/. Prose is not touched."""
import csv
import os
import re
import sys

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
page = os.path.join(root, "EVALUATION.md")
text = open(page, encoding="utf-8").read()


def summary(match):
    name = match.group(1)
    md = open(os.path.join(root, "docs/evaluation", name, "summary.md"), encoding="utf-8").read()
    lines = md.splitlines()
    heading = [l for l in lines if l and not l.startswith("|")][:2]
    table = [l for l in lines if l.startswith("|")]
    rows = list(csv.DictReader(open(os.path.join(root, "docs/evaluation", name, "summary.csv"))))
    strategies = ",".join(r["strategy"] for r in rows)
    scenario = name[:-len("-modes")] if name.endswith("-modes") else name
    body = "\n".join(["`podsearch compare large-scenarios/%s.toml --seeds 16 --targets 200 "
                      "--strategies %s`: " % (scenario, strategies)
                      + heading[0].split(": ", 1)[1] + "; " + heading[1], ""] + table)
    return "<!-- summary:%s -->\n%s\n<!-- /summary -->" % (name, body)


def sensitivity(_):
    out = []
    base = os.path.join(root, "docs/evaluation/sensitivity")
    for name in sorted(os.listdir(base)):
        for key in ["search.beta", "search.sensing_radius", "robots.random"]:
            f = os.path.join(base, name, key, "sweep.csv")
            if not os.path.exists(f):
                continue
            rows = list(csv.DictReader(open(f)))
            values = list(dict.fromkeys(r["value"] for r in rows))
            strategies = list(dict.fromkeys(r["strategy"] for r in rows))
            out.append("`%s`, `%s`:\n" % (name, key))
            out.append("| strategy | " + " | ".join(values) + " |")
            out.append("| --- |" + " --- |" * len(values))
            for s in strategies:
                edt = {r["value"]: float(r["edt_median"]) for r in rows if r["strategy"] == s}
                best = {v: min(float(r["edt_median"]) for r in rows if r["value"] == v) for v in values}
                cells = [("**%.1f**" if edt[v] == best[v] else "%.1f") % edt[v] for v in values]
                out.append("| `%s` | " % s + " | ".join(cells) + " |")
            out.append("")
    return "<!-- sensitivity -->\n%s\n<!-- /sensitivity -->" % "\n".join(out).rstrip()


text = re.sub(r"<!-- summary:([\w-]+) -->.*?<!-- /summary -->", summary, text, flags=re.S)
text = re.sub(r"<!-- sensitivity -->.*?<!-- /sensitivity -->", sensitivity, text, flags=re.S)
open(page, "w", encoding="utf-8").write(text)
print("EVALUATION.md: tables filled from docs/evaluation/", file=sys.stderr)

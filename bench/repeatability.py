#!/usr/bin/env python3
"""Repeatability: the same photos run N times in fresh workspaces (issue 30).

For the shipped photos and one LAD photo set (rendered once by `headfit
synth`), each matcher (reconstruct.matcher colmap and headfit) and each
thread count (1 and 2), N fresh `headfit run`s; printed per configuration:
the spread (max - min over the runs) of every parameter, the largest and its
parameter, and param_mae against the truth per run. Written to
OUT_DIR/repeatability.md.

  python3 bench/repeatability.py [--runs 5] [--sets shipped,lad]
                                 [--matchers colmap,headfit] [--threads 1,2] [-o OUT_DIR]
"""
import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAD = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "lad", "avatar_lad.xml"))


def headfit(args, log):
    exe = os.environ.get("HEADFIT", os.path.join(ROOT, "build", "headfit"))
    with open(log, "a") as out:
        return subprocess.run([exe] + args, stdout=out, stderr=subprocess.STDOUT).returncode


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--sets", default="shipped,lad")
    parser.add_argument("--matchers", default="colmap,headfit")
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("-o", "--output", default=os.path.join(ROOT, "work", "repeatability"))
    args = parser.parse_args()
    os.makedirs(args.output, exist_ok=True)
    log = os.path.join(args.output, "log.txt")
    sets = {"shipped": (os.path.join(ROOT, "sample_data", "photos"),
                        os.path.join(ROOT, "sample_data", "model"))}
    if "lad" in args.sets.split(","):
        if not os.path.exists(LAD):
            sys.exit(f"{LAD}: not found (the LAD head is read from ../shared/data)")
        photos = os.path.join(args.output, "lad_photos")
        if not os.path.exists(os.path.join(photos, "truth.json")):
            if headfit(["synth", "--model", LAD, "-o", photos, "--random", "101", "--views", "12",
                        "--annotations", "-q"], log) != 0:
                sys.exit(f"synth failed (see {log})")
        sets["lad"] = (photos, LAD)
    lines = ["# Repeatability", "",
             "| set | matcher | threads | runs | largest spread (parameter) | param_mae per run |",
             "|---|---|---|---|---|---|"]
    for set_name in args.sets.split(","):
        photos, model = sets[set_name]
        for matcher in args.matchers.split(","):
            for threads in args.threads.split(","):
                params, maes = [], []
                for run in range(args.runs):
                    work = os.path.join(args.output, f"{set_name}_{matcher}_{threads}_{run}")
                    code = headfit(["run", photos, "-o", work, "--model", model, "-q", "--force",
                                    "--set", f"reconstruct.matcher={matcher}",
                                    "--set", f"reconstruct.num_threads={threads}"], log)
                    if code != 0:
                        print(f"{work}: exit {code} (see {log})", flush=True)
                        continue
                    params.append(json.load(open(os.path.join(work, "fit", "params.json")))["params"])
                    if headfit(["eval", work, "--truth", os.path.join(photos, "truth.json"), "-q"],
                               log) == 0:
                        maes.append(json.load(open(os.path.join(work, "eval.json")))["param_mae"])
                if not params:
                    continue
                spread = {k: max(p[k] for p in params) - min(p[k] for p in params)
                          for k in params[0]}
                worst = max(spread, key=spread.get)
                line = (f"| {set_name} | {matcher} | {threads} | {len(params)} | "
                        f"{spread[worst]:.4f} ({worst}) | "
                        f"{' '.join(f'{m:.4f}' for m in maes)} |")
                lines.append(line)
                print(line, flush=True)
                top = sorted(spread.items(), key=lambda kv: -kv[1])[:5]
                print("   ", ", ".join(f"{k} {v:.4f}" for k, v in top), flush=True)
    with open(os.path.join(args.output, "repeatability.md"), "w") as out:
        out.write("\n".join(lines) + "\n")
    print(f"\n{args.output}/repeatability.md")


if __name__ == "__main__":
    main()

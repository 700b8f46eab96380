#!/usr/bin/env python3
"""Seed sweep: accuracy on faces nobody tuned for (issue 29).

For each model, N fresh random faces (seeds drawn at run time from the OS and
printed, so that no figure can be tuned to them) are rendered as a 12-view
ring by `headfit synth`, run through `headfit run` with exact landmarks
(the renderer's annotations) and with dlib's, and compared with the truth by
`headfit eval`. Printed: param_mae per face, the median and the worst, and how
often the reported uncertainty covers the error (|error| <= 2 u); each
parameter's error over the faces; and what the prior alone would score (the
model's neutral values, and 0.5 for every slider), since the fit must not be
worse than that. Written to OUT_DIR: sweep.csv (one row per face and
condition), parameters.csv (per-parameter errors), summary.md and plot.svg
(param_mae per face as a box plot per model and landmarks, and the mean error
per parameter).

  python3 bench/seed_sweep.py [--faces 10] [--models sample,lad]
                              [--landmarks exact,dlib] [-o OUT_DIR] [--seeds S1,S2,...]

Each face takes one `headfit run` (15-30 s on two cores) per condition.
"""
import argparse
import csv
import json
import os
import random
import re
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = {
    "sample": os.path.join(ROOT, "sample_data", "model"),
    "lad": os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "lad", "avatar_lad.xml")),
}


def headfit(args, log):
    exe = os.environ.get("HEADFIT", os.path.join(ROOT, "build", "headfit"))
    with open(log, "a") as out:
        return subprocess.run([exe] + args, stdout=out, stderr=subprocess.STDOUT).returncode


def neutral_values(model, log):
    """alpha0 of every fitted parameter, from `headfit model info`."""
    exe = os.environ.get("HEADFIT", os.path.join(ROOT, "build", "headfit"))
    text = subprocess.run([exe, "model", "info", model], capture_output=True,
                          text=True).stdout
    values = {}
    # k  name (may hold spaces)  id  min  max  neutral  alpha0  fitted  moved
    row = re.compile(r"^\s*\d+\s+(.+?)\s+\S+\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(yes|no)\s+\d+\s*$")
    for line in text.splitlines():
        match = row.match(line)
        if match:
            values[match.group(1)] = float(match.group(5))
    if not values:
        sys.exit(f"`headfit model info {model}` listed no parameters")
    return values


def box(values, x, width, scale, colour):
    """SVG of one box plot (quartiles, median, whiskers at min and max)."""
    if not values:
        return ""
    v = sorted(values)
    q = statistics.quantiles(v, n=4) if len(v) > 1 else [v[0]] * 3
    y = lambda value: 20 + (1.0 - min(value, scale) / scale) * 300
    parts = [
        f'<line x1="{x + width / 2}" x2="{x + width / 2}" y1="{y(v[-1])}" y2="{y(v[0])}" '
        f'stroke="#444"/>',
        f'<rect x="{x}" y="{y(q[2])}" width="{width}" height="{max(1, y(q[0]) - y(q[2]))}" '
        f'fill="{colour}" stroke="#444"/>',
        f'<line x1="{x}" x2="{x + width}" y1="{y(q[1])}" y2="{y(q[1])}" stroke="#000" '
        f'stroke-width="2"/>',
    ]
    parts += [f'<circle cx="{x + width / 2}" cy="{y(value)}" r="2" fill="#000"/>' for value in v]
    return "\n".join(parts)


def write_svg(path, rows, per_parameter):
    conditions = sorted({(r["model"], r["landmarks"]) for r in rows if r["param_mae"] != ""})
    scale = max([float(r["param_mae"]) for r in rows if r["param_mae"] != ""] + [0.05]) * 1.1
    svg = ['<svg xmlns="http://www.w3.org/2000/svg" width="1100" height="420" '
           'font-family="sans-serif" font-size="11">',
           '<text x="10" y="14">param_mae per face (box: quartiles, bar: median)</text>']
    for i, (model, landmarks) in enumerate(conditions):
        values = [float(r["param_mae"]) for r in rows
                  if r["model"] == model and r["landmarks"] == landmarks and r["param_mae"] != ""]
        x = 60 + i * 90
        svg.append(box(values, x, 40, scale, "#9cf" if landmarks == "exact" else "#fc9"))
        svg.append(f'<text x="{x - 5}" y="340">{model} {landmarks}</text>')
    for tick in range(5):
        value = scale * tick / 4
        y = 20 + (1.0 - tick / 4) * 300
        svg.append(f'<text x="5" y="{y + 4}">{value:.3f}</text>')
        svg.append(f'<line x1="50" x2="{60 + 90 * len(conditions)}" y1="{y}" y2="{y}" '
                   f'stroke="#ddd"/>')
    # Mean error per parameter of the first condition with most parameters.
    x0 = 120 + 90 * len(conditions)
    svg.append(f'<text x="{x0}" y="14">mean |error| per parameter</text>')
    largest = sorted(per_parameter.items(), key=lambda kv: -statistics.mean(kv[1]))[:40]
    top = max([statistics.mean(errors) for _, errors in largest] + [1e-9])
    for j, (key, errors) in enumerate(largest):
        mean = statistics.mean(errors)
        y = 24 + j * 9.5
        svg.append(f'<rect x="{x0 + 230}" y="{y}" width="{mean / top * 380}" height="7" '
                   f'fill="{"#69c" if key[1] == "exact" else "#e96"}"/>')
        svg.append(f'<text x="{x0}" y="{y + 7}">{key[0]} {key[1]} {key[2]}</text>')
        svg.append(f'<text x="{x0 + 235 + mean / top * 380}" y="{y + 7}">{mean:.3f}</text>')
    svg.append("</svg>")
    with open(path, "w") as out:
        out.write("\n".join(svg))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--faces", type=int, default=10)
    parser.add_argument("--models", default="sample,lad")
    parser.add_argument("--landmarks", default="exact,dlib")
    parser.add_argument("--seeds", default="", help="comma-separated seeds instead of fresh ones")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a config override for every run (repeatable)")
    parser.add_argument("-o", "--output", default=os.path.join(ROOT, "work", "seed_sweep"))
    args = parser.parse_args()
    os.makedirs(args.output, exist_ok=True)
    log = os.path.join(args.output, "log.txt")
    if args.seeds:
        seeds = [int(s) for s in args.seeds.split(",")]
    else:
        draw = random.SystemRandom()
        seeds = [draw.randrange(1000, 2**31) for _ in range(args.faces)]
    print("seeds:", ",".join(str(s) for s in seeds), flush=True)

    rows = []
    per_parameter = {}  # (model, landmarks, parameter) -> [|error|]
    for model_name in args.models.split(","):
        model = MODELS[model_name]
        if not os.path.exists(model):
            sys.exit(f"{model}: not found (the LAD head is read from ../shared/data)")
        neutral = neutral_values(model, log)
        for seed in seeds:
            photos = os.path.join(args.output, f"{model_name}_{seed}", "photos")
            if headfit(["synth", "--model", model, "-o", photos, "--random", str(seed),
                        "--views", "12", "--annotations", "-q"], log) != 0:
                sys.exit(f"synth failed for seed {seed} (see {log})")
            truth = json.load(open(os.path.join(photos, "truth.json")))["params"]
            prior_neutral = statistics.mean(abs(neutral.get(k, 0.5) - v) for k, v in truth.items())
            prior_half = statistics.mean(abs(0.5 - v) for v in truth.values())
            for landmarks in args.landmarks.split(","):
                work = os.path.join(args.output, f"{model_name}_{seed}", f"work_{landmarks}")
                backend = "file" if landmarks == "exact" else "dlib"
                start = time.time()
                code = headfit(["run", photos, "-o", work, "--model", model, "-q", "--force",
                                "--set", f"landmarks.backend={backend}"] +
                               [a for kv in args.set for a in ("--set", kv)], log)
                seconds = time.time() - start
                row = {"model": model_name, "seed": seed, "landmarks": landmarks,
                       "param_mae": "", "param_max_err": "", "coverage": "",
                       "covered": "", "pairs": "", "verdict": "",
                       "prior_neutral_mae": f"{prior_neutral:.4f}",
                       "prior_half_mae": f"{prior_half:.4f}", "seconds": f"{seconds:.1f}",
                       "error": ""}
                if code == 0 and headfit(["eval", work, "--truth",
                                          os.path.join(photos, "truth.json"), "-q"], log) == 0:
                    result = json.load(open(os.path.join(work, "eval.json")))
                    row["param_mae"] = f"{result['param_mae']:.4f}"
                    row["param_max_err"] = f"{result['param_max_err']:.4f}"
                    if "uncertainty_coverage" in result:
                        row["coverage"] = f"{result['uncertainty_coverage']:.3f}"
                        row["covered"] = result["uncertainty_covered"]
                        row["pairs"] = result["uncertainty_count"]
                    row["verdict"] = (result.get("quality") or {}).get("verdict_line", "")
                    # The prior over the parameters param_mae counts (the fitted ones).
                    fitted = [k for k in result.get("param_errors", {}) if k in truth]
                    if fitted:
                        row["prior_neutral_mae"] = "%.4f" % statistics.mean(
                            abs(neutral.get(k, 0.5) - truth[k]) for k in fitted)
                        row["prior_half_mae"] = "%.4f" % statistics.mean(
                            abs(0.5 - truth[k]) for k in fitted)
                    for name, error in result.get("param_errors", {}).items():
                        per_parameter.setdefault((model_name, landmarks, name), []).append(error)
                else:
                    row["error"] = f"exit {code} (see {log})"
                rows.append(row)
                print(f"{model_name:6s} seed {seed:10d} {landmarks:5s} param_mae "
                      f"{row['param_mae'] or 'failed':7s} (prior: neutral "
                      f"{row['prior_neutral_mae']}, 0.5 {row['prior_half_mae']})  "
                      f"{seconds:5.1f} s  coverage {row['coverage'] or '-'}  {row['verdict']}",
                      flush=True)

    with open(os.path.join(args.output, "sweep.csv"), "w", newline="") as out:
        writer = csv.DictWriter(out, fieldnames=list(rows[0].keys()))
        writer.writeheader()
        writer.writerows(rows)
    with open(os.path.join(args.output, "parameters.csv"), "w", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(["model", "landmarks", "parameter", "mean_abs_error", "max_abs_error",
                         "faces"])
        for (model_name, landmarks, name), errors in sorted(per_parameter.items()):
            writer.writerow([model_name, landmarks, name, f"{statistics.mean(errors):.4f}",
                             f"{max(errors):.4f}", len(errors)])
    summary = ["# Seed sweep", "", f"Seeds: {', '.join(str(s) for s in seeds)}", "",
               "| model | landmarks | faces | param_mae median | worst | prior (neutral) median "
               "| prior (0.5) median | worse than neutral | worse than 0.5 | failed "
               "| uncertainty coverage |",
               "|---|---|---|---|---|---|---|---|---|---|---|"]
    print("\nsummary")
    all_covered = all_pairs = 0
    for model_name in args.models.split(","):
        for landmarks in args.landmarks.split(","):
            group = [r for r in rows if r["model"] == model_name and r["landmarks"] == landmarks]
            done = [r for r in group if r["param_mae"] != ""]
            maes = [float(r["param_mae"]) for r in done]
            worse = sum(float(r["param_mae"]) > float(r["prior_neutral_mae"]) for r in done)
            worse_half = sum(float(r["param_mae"]) > float(r["prior_half_mae"]) for r in done)
            neutral_median = statistics.median(float(r["prior_neutral_mae"]) for r in group)
            half_median = statistics.median(float(r["prior_half_mae"]) for r in group)
            covered = sum(int(r["covered"]) for r in done if r["pairs"] != "")
            pairs = sum(int(r["pairs"]) for r in done if r["pairs"] != "")
            all_covered += covered
            all_pairs += pairs
            line = (f"| {model_name} | {landmarks} | {len(done)} | "
                    f"{statistics.median(maes) if maes else float('nan'):.4f} | "
                    f"{max(maes) if maes else float('nan'):.4f} | {neutral_median:.4f} | "
                    f"{half_median:.4f} | {worse} | {worse_half} | {len(group) - len(done)} | "
                    + (f"{covered / pairs:.3f} ({covered} of {pairs}) |" if pairs else "- |"))
            summary.append(line)
            print(line)
    if all_pairs:
        line = (f"Uncertainty coverage over the sweep (|error| <= 2 uncertainty, fitted "
                f"(face, parameter) pairs): {all_covered / all_pairs:.3f} "
                f"({all_covered} of {all_pairs})")
        summary += ["", line]
        print(line)
    summary += ["", "Largest mean per-parameter errors:", ""]
    for (model_name, landmarks, name), errors in sorted(
            per_parameter.items(), key=lambda kv: -statistics.mean(kv[1]))[:15]:
        summary.append(f"- {model_name} {landmarks} {name}: mean {statistics.mean(errors):.3f}, "
                       f"max {max(errors):.3f}")
    with open(os.path.join(args.output, "summary.md"), "w") as out:
        out.write("\n".join(summary) + "\n")
    write_svg(os.path.join(args.output, "plot.svg"), rows, per_parameter)
    print(f"\n{args.output}/summary.md, sweep.csv, parameters.csv, plot.svg")


if __name__ == "__main__":
    main()

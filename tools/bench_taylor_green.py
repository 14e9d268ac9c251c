#!/usr/bin/env python3
"""Times the Taylor-Green vortex in PySPH and in libifpm, side by side, one thread each.

    bench_taylor_green.py [--sizes N...] [--methods fpm ifpm sph] [--repeats R] [--threads T...]
                          [--skip-pysph] [--ifpm-scene PATH] [--scene PATH]
                          [--pysph-python PATH] [--out DIR]

The flow: the periodic unit box, u = -cos(2 pi x) sin(2 pi y), v = sin(2 pi x) cos(2 pi y),
decaying as exp(-8 pi^2 t / Re) at Re = 100, from t = 0 to t = 2 on N x N particles
(default N = 50 and 100).

- PySPH (Debian's python3-pysph) runs its own example, pysph.examples.taylor_green, with the
  EDAC scheme, --nx N --tf 2 --no-openmp and OMP_NUM_THREADS=1. The example's __main__ also
  post-processes and plots (with matplotlib), so the timed process calls its application class
  to solve alone, with the same options; a second, untimed process runs the example's own
  post-processing, which writes results.npz (t, l1, p_l1, ...), and reads the number of steps
  (solver_data's count) from the last output file. One untimed warm-up run at N = 10 first
  compiles PySPH's Cython extensions into ~/.pysph.
- libifpm runs examples/scenes/taylor_green.ini through ifpm-scene with each method
  (--set scene.method=M --set particles.n="N N", no VTK frames, the CSV into the work
  directory) on OMP_NUM_THREADS=T threads for each T of --threads, and reads the CSV's last row.

Per run: the wall time of the process (time.perf_counter around it; the median of R runs), the
number of time steps (one step whatever its stages), particle-steps per second = N^2 steps /
wall, and the l1 errors at the final time against the exact solution, PySPH's definitions
(libifpm's CSV uses the same): velocity mean | |v| - |v_e| | / mean |v_e| over the particles
(speeds), pressure mean |p - p_e| / max |p_e| (PySPH's p less its SPH average). Then the ratio
of PySPH EDAC's wall time to each one-thread libifpm run's at the same size, and for T > 1 the
speed-up over the same method on one thread.

Prints a Markdown table, also written to DIR/taylor_green_bench.md (DIR: --out, default
out/taylor_green_bench). Exit status 1 if a run fails (its command and the tail of its stderr
are printed), 2 on a usage error.
"""
import argparse
import csv
import datetime
import json
import os
import pathlib
import re
import shlex
import shutil
import statistics
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
T_END = 2.0
WARM_UP_NX = 10
STDERR_TAIL_LINES = 25
LIBIFPM_METHODS = ("fpm", "ifpm", "sph")

# Solves alone: what the example's __main__ does before its post-processing. Its output
# files' names would otherwise come from sys.argv[0], "-c".
PYSPH_SOLVE = ("from pysph.examples.taylor_green import TaylorGreen; "
               "TaylorGreen(fname='taylor_green').run()")

# The example's own post-processing of an output directory (argv[1]); the plots it makes after
# writing results.npz need matplotlib, which may be missing. Prints one line, RESULT {json}.
# Written to DIR/pysph_post_process.py and run from there.
PYSPH_POST_PROCESS = """\
import glob, json, os, re, sys
import numpy
from pysph.examples.taylor_green import TaylorGreen
from pysph.solver.utils import load
out_dir = sys.argv[1]
try:
    TaylorGreen(fname="taylor_green").post_process(out_dir)
except ModuleNotFoundError as error:
    if error.name != "matplotlib":
        raise
results = numpy.load(os.path.join(out_dir, "results.npz"))
outputs = [f for f in glob.glob(os.path.join(out_dir, "taylor_green_*.npz"))
           if re.search(r"_(\\d+)\\.npz$", f)]
last = max(outputs, key=lambda f: int(re.search(r"_(\\d+)\\.npz$", f).group(1)))
solver_data = load(last)["solver_data"]
with open(os.path.join(out_dir, "taylor_green.info")) as f:
    info = json.load(f)
print("RESULT " + json.dumps({
    "t": float(results["t"][-1]), "l1_velocity": float(results["l1"][-1]),
    "l1_pressure": float(results["p_l1"][-1]), "linf_velocity": float(results["linf"][-1]),
    "steps": int(solver_data["count"]), "t_last_output": float(solver_data["t"]),
    "solve_seconds": float(info["cpu_time"])}))
"""


class RunFailed(Exception):
    """A benchmark process that exited non-zero or left no usable result."""


def parse_arguments(argv):
    parser = argparse.ArgumentParser(
        description="Times the Taylor-Green vortex in PySPH (EDAC) and libifpm.")
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 100], metavar="N",
                        help="particles per side (default: 50 100)")
    parser.add_argument("--methods", nargs="*", default=list(LIBIFPM_METHODS),
                        choices=LIBIFPM_METHODS,
                        help="libifpm methods (default: all three; none: PySPH alone)")
    parser.add_argument("--repeats", type=int, default=1, metavar="R",
                        help="runs per case, the median wall time is reported (default: 1)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1], metavar="T",
                        help="libifpm thread counts (default: 1); PySPH runs on one")
    parser.add_argument("--skip-pysph", action="store_true", help="run libifpm alone")
    parser.add_argument("--ifpm-scene", default=str(REPO / "build" / "src" / "cli" / "ifpm-scene"),
                        metavar="PATH", help="the ifpm-scene program, a path or a name on PATH"
                        " (default: build/src/cli/ifpm-scene)")
    parser.add_argument("--scene", type=pathlib.Path,
                        default=REPO / "examples" / "scenes" / "taylor_green.ini", metavar="PATH",
                        help="the scene file (default: examples/scenes/taylor_green.ini)")
    parser.add_argument("--pysph-python", default="/usr/bin/python3", metavar="PATH",
                        help="the interpreter PySPH is installed for (default: /usr/bin/python3)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/taylor_green_bench"),
                        metavar="DIR", help="work directory (default: out/taylor_green_bench)")
    options = parser.parse_args(argv)
    if options.repeats < 1:
        parser.error("--repeats must be at least 1")
    if min(options.sizes) < 2:
        parser.error("--sizes must be at least 2")
    if min(options.threads) < 1:
        parser.error("--threads must be at least 1")
    options.sizes = sorted(set(options.sizes))
    options.threads = sorted(set(options.threads))
    options.methods = [m for m in LIBIFPM_METHODS if m in options.methods]
    if os.sep not in options.ifpm_scene:
        options.ifpm_scene = shutil.which(options.ifpm_scene) or options.ifpm_scene
    options.ifpm_scene = os.path.abspath(options.ifpm_scene)
    options.scene = options.scene.resolve()
    return options


def run_process(command, env_overrides, purpose):
    """Runs command to its end; returns (wall seconds, stdout). Raises RunFailed if it fails."""
    env = dict(os.environ, **env_overrides)
    start = time.perf_counter()
    try:
        completed = subprocess.run(command, env=env, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
    except OSError as error:
        raise RunFailed(failure_message(command, env_overrides, purpose, str(error), ""))
    wall = time.perf_counter() - start
    if completed.returncode != 0:
        raise RunFailed(failure_message(command, env_overrides, purpose,
                                        f"exit status {completed.returncode}", completed.stderr))
    return wall, completed.stdout


def failure_message(command, env_overrides, purpose, what, output, stream="stderr"):
    shown = " ".join(f"{k}={v}" for k, v in env_overrides.items())
    lines = [f"{purpose} failed ({what}):",
             "  " + " ".join(filter(None, [shown, shlex.join(str(c) for c in command)]))]
    tail = output.strip().splitlines()[-STDERR_TAIL_LINES:]
    if tail:
        lines.append(f"  last lines of its {stream}:")
        lines += [f"    {line}" for line in tail]
    else:
        lines.append(f"  (nothing on its {stream})")
    return "\n".join(lines)


def fresh_directory(path):
    if path.exists():
        shutil.rmtree(path)
    path.mkdir(parents=True)
    return path


# ---------------------------------------------------------------------------------------- PySPH

def pysph_solve_command(options, nx, out_dir, final_time):
    return [options.pysph_python, "-c", PYSPH_SOLVE, "--scheme", "edac", "--nx", str(nx),
            "--tf", repr(final_time), "--no-openmp", "-q", "-d", str(out_dir)]


def pysph_post_process(options, out_dir, purpose):
    script = options.out / "pysph_post_process.py"
    script.write_text(PYSPH_POST_PROCESS)
    command = [options.pysph_python, str(script), str(out_dir)]
    _, stdout = run_process(command, {"OMP_NUM_THREADS": "1"}, purpose)
    for line in reversed(stdout.splitlines()):
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise RunFailed(failure_message(command, {}, purpose, "no RESULT line", stdout, "stdout"))


def pysph_version(options):
    command = [options.pysph_python, "-c", "import pysph; print(pysph.__version__)"]
    completed = subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if completed.returncode != 0:
        raise RunFailed(failure_message(command, {}, "importing PySPH",
                                        f"exit status {completed.returncode}", completed.stderr)
                        + "\n  (Debian: apt-get install --no-install-recommends python3-pysph)")
    return completed.stdout.strip()


def pysph_warm_up(options):
    """Compiles PySPH's extensions (solver and post-processing) outside the timed runs."""
    out_dir = fresh_directory(options.out / "pysph_warm_up")
    command = pysph_solve_command(options, WARM_UP_NX, out_dir, 0.01)
    run_process(command, {"OMP_NUM_THREADS": "1"}, "PySPH warm-up")
    pysph_post_process(options, out_dir, "PySPH warm-up post-processing")


def run_pysph(options, nx, repeat):
    out_dir = fresh_directory(options.out / f"pysph_edac_n{nx}_run{repeat}")
    command = pysph_solve_command(options, nx, out_dir, T_END)
    purpose = f"PySPH EDAC, {nx}x{nx}"
    wall, stdout = run_process(command, {"OMP_NUM_THREADS": "1"}, purpose)
    result = pysph_post_process(options, out_dir, purpose + ", post-processing")
    # The example prints "Taylor green vortex problem :: nfluid = N, dt = DT".
    printed = re.search(r"nfluid = (\d+), dt = (\S+)", stdout)
    if printed and int(printed.group(1)) != nx * nx:
        raise RunFailed(f"{purpose}: the example reports {printed.group(1)} particles, "
                        f"expected {nx * nx}")
    return {"wall": wall, "steps": result["steps"], "t": result["t"],
            "l1_velocity": result["l1_velocity"], "l1_pressure": result["l1_pressure"],
            "example_dt": float(printed.group(2)) if printed else None,
            "solve_seconds": result["solve_seconds"]}


# -------------------------------------------------------------------------------------- libifpm

def check_libifpm(options):
    if not os.access(options.ifpm_scene, os.X_OK):
        raise RunFailed(f"no ifpm-scene program at {options.ifpm_scene} (build it, or pass "
                        f"--ifpm-scene PATH)")
    if not options.scene.is_file():
        raise RunFailed(f"no scene file at {options.scene} (pass --scene PATH)")
    help_text = subprocess.run([options.ifpm_scene, "--help"], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True).stdout
    version = subprocess.run([options.ifpm_scene, "--version"], stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True).stdout.strip()
    return "--quiet" in help_text, version


def last_csv_row(path, purpose):
    """The last row of a scene's CSV as {column: text}; RunFailed if there is none."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as error:
        raise RunFailed(f"{purpose}: cannot read its CSV: {error}")
    if not rows:
        raise RunFailed(f"{purpose}: its CSV {path} has no row")
    return rows[-1]


def csv_number(row, column, path, purpose):
    text = (row.get(column) or "").strip()
    try:
        return float(text)
    except ValueError:
        raise RunFailed(f"{purpose}: its CSV {path} has no number in column '{column}' "
                        f"(last row: {row})") from None


def read_scene_csv(path, purpose):
    """The final step, time and errors; the pressure error may be missing (None)."""
    row = last_csv_row(path, purpose)
    pressure_given = (row.get("l1_pressure") or "").strip() != ""
    return {"steps": int(csv_number(row, "step", path, purpose)),
            "t": csv_number(row, "t", path, purpose),
            "l1_velocity": csv_number(row, "l1_velocity", path, purpose),
            "l1_pressure": csv_number(row, "l1_pressure", path, purpose) if pressure_given
            else None}


def run_libifpm(options, method, nx, threads, repeat, quiet):
    csv_path = options.out / f"ifpm_{method}_n{nx}_t{threads}_run{repeat}.csv"
    if csv_path.exists():
        csv_path.unlink()
    # SPH has no order-2 Hessian: its Laplacian is its own (auto: Brookshaw's).
    laplacian = ["--set", "scene.laplacian=auto"] if method == "sph" else []
    command = [options.ifpm_scene, str(options.scene), *laplacian,
               "--set", f"scene.method={method}", "--set", f"particles.n={nx} {nx}",
               "--set", f"output.csv={csv_path}", "--set", "output.vtk="]
    if quiet:
        command.append("--quiet")
    purpose = f"libifpm {method}, {nx}x{nx}, {threads} thread(s)"
    wall, _ = run_process(command, {"OMP_NUM_THREADS": str(threads)}, purpose)
    result = read_scene_csv(csv_path, purpose)
    result["wall"] = wall
    return result


# ---------------------------------------------------------------------------------------- table

def median_of_runs(runs):
    """The last run's figures with the median wall time of all; steps must agree."""
    steps = {run["steps"] for run in runs}
    if len(steps) > 1:
        raise RunFailed(f"repeated runs took different numbers of steps: {sorted(steps)}")
    summary = dict(runs[-1])
    summary["wall"] = statistics.median(run["wall"] for run in runs)
    return summary


def check_final_time(summary, purpose):
    if abs(summary["t"] - T_END) > 1e-6 * T_END:
        raise RunFailed(f"{purpose} stopped at t = {summary['t']:.9g}, not t = {T_END:g}")


def per_second(value):
    exponent = len(str(int(value))) - 1 if value >= 1 else 0
    return f"{value / 10 ** exponent:.2f}e{exponent}"


def percent(value):
    return "" if value is None else f"{100 * value:.3g} %"


def seconds(value):
    return f"{value:.2f}" if value < 100 else f"{value:.1f}"


def markdown_table(rows, pysph_wall_by_size, one_thread_wall):
    header = ("| code | method | particles | threads | steps | dt | wall (s) | particle-steps/s "
              "| l1 velocity | l1 pressure | PySPH EDAC wall / this | speed-up over 1 thread |")
    lines = [header, "|" + "---|" * header.count(" | ") + "---|"]
    for row in rows:
        nx = row["nx"]
        particles = nx * nx
        pysph_wall = pysph_wall_by_size.get(nx)
        ratio = f"{pysph_wall / row['wall']:.2f}" if pysph_wall and row["threads"] == 1 else ""
        speed_up = ""
        base = one_thread_wall.get((row["code"], row["method"], nx))
        if row["threads"] > 1 and base:
            speed_up = f"{base / row['wall']:.2f}x"
        lines.append(
            f"| {row['code']} | {row['method']} | {nx}x{nx} | {row['threads']} | {row['steps']} "
            f"| {row['t'] / row['steps']:.4g} | {seconds(row['wall'])} "
            f"| {per_second(particles * row['steps'] / row['wall'])} "
            f"| {percent(row['l1_velocity'])} | {percent(row['l1_pressure'])} | {ratio} "
            f"| {speed_up} |")
    return lines


def notes(options, rows, pysph_release, libifpm_version):
    runs = "one run" if options.repeats == 1 else f"the median of {options.repeats} runs"
    lines = ["", f"Wall time: {runs} of the whole process (start-up, set-up, solve to t = 2, CSV or output files);"
             " dt is t / steps. One thread each unless stated."]
    pysph_rows = [row for row in rows if row["code"] == "PySPH"]
    if pysph_rows:
        lines.append(f"PySPH {pysph_release}: pysph.examples.taylor_green --scheme edac --nx N "
                     "--tf 2 --no-openmp, OMP_NUM_THREADS=1, Re = 100, its output every 100 steps;"
                     " steps from the last output file's solver count; l1 from its"
                     " post-processing (results.npz, untimed). Its own solve time"
                     " (\"Run took\", set-up excluded): " + ", ".join(
                         f"{row['nx']}x{row['nx']} {row['solve_seconds']:.2f} s"
                         + (f" (example's dt {row['example_dt']:.6g})" if row["example_dt"] else "")
                         for row in pysph_rows) + ".")
    if any(row["code"] == "libifpm" for row in rows):
        lines.append(f"libifpm: {libifpm_version or 'ifpm-scene'} on {options.scene.name}"
                     " (--set scene.method=M particles.n=\"N N\", output.vtk removed; sph with"
                     " scene.laplacian=auto, its Brookshaw form),"
                     " the CSV's last row.")
    return lines


def main(argv):
    options = parse_arguments(argv)
    command_line = shlex.join([sys.argv[0]] + argv)
    options.out.mkdir(parents=True, exist_ok=True)
    rows, failures = [], []
    try:
        quiet, libifpm_version = False, ""
        if options.methods:
            quiet, libifpm_version = check_libifpm(options)
        pysph_release = "" if options.skip_pysph else pysph_version(options)
        for nx in options.sizes:
            for method in options.methods:
                for threads in options.threads:
                    purpose = f"libifpm {method}, {nx}x{nx}, {threads} thread(s)"
                    print(f"running {purpose} ...", file=sys.stderr, flush=True)
                    try:
                        runs = [run_libifpm(options, method, nx, threads, repeat, quiet)
                                for repeat in range(1, options.repeats + 1)]
                        summary = median_of_runs(runs)
                        check_final_time(summary, purpose)
                    except RunFailed as failure:  # reported in the table, the others still run
                        print(failure, file=sys.stderr)
                        failures.append(f"{purpose}: " + str(failure).splitlines()[-1].strip())
                        continue
                    rows.append(dict(summary, code="libifpm", method=method, nx=nx,
                                     threads=threads))
        if not options.skip_pysph:
            print("PySPH warm-up (compiles its extensions) ...", file=sys.stderr, flush=True)
            pysph_warm_up(options)
            for nx in options.sizes:
                purpose = f"PySPH EDAC, {nx}x{nx}"
                print(f"running {purpose} ...", file=sys.stderr, flush=True)
                runs = [run_pysph(options, nx, repeat) for repeat in range(1, options.repeats + 1)]
                summary = median_of_runs(runs)
                check_final_time(summary, purpose)
                rows.append(dict(summary, code="PySPH", method="edac", nx=nx, threads=1))
    except RunFailed as failure:
        print(failure, file=sys.stderr)
        return 1

    rows.sort(key=lambda row: (row["nx"], row["code"] != "PySPH",
                               LIBIFPM_METHODS.index(row["method"]) if row["code"] == "libifpm"
                               else 0, row["threads"]))
    pysph_wall_by_size = {row["nx"]: row["wall"] for row in rows if row["code"] == "PySPH"}
    one_thread_wall = {(row["code"], row["method"], row["nx"]): row["wall"]
                       for row in rows if row["threads"] == 1}
    stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    load = ", ".join(f"{value:.2f}" for value in os.getloadavg())
    report = [f"    {command_line}", "",
              f"Taylor-Green vortex, Re = 100, t = 0 to 2, periodic unit box; {stamp},"
              f" {os.cpu_count()} CPU(s), load average {load} at the end.", ""]
    report += markdown_table(rows, pysph_wall_by_size, one_thread_wall)
    report += notes(options, rows, pysph_release, libifpm_version)
    if failures:
        report += ["", "Runs that did not reach t = 2:"] + [f"- {failure}" for failure in failures]
    text = "\n".join(report) + "\n"
    sys.stdout.write(text)
    (options.out / "taylor_green_bench.md").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/bin/sh
# Runs gaintune's micro-benchmarks and tuning runs, the SciPy peer and the GNU Octave peer in one
# run on this machine, one core each (taskset when present, one BLAS thread), and prints medians
# and ratios as markdown.
#   bench/peers/run_peers.sh [BUILD_DIR] [REPETITIONS]
# BUILD_DIR (default build-bench) must hold gaintune and gaintune_micro_bench
# (cmake -DGAINTUNE_BUILD_BENCH=ON). GAINTUNE_BENCH_CPU picks the core (default 1);
# REPORT_ONLY=1 prints the report from the JSON files of the last run without running anything.
# Writes bench/out/peers/{gaintune,gaintune_peer_objective,gaintune_tune,scipy,octave}.json.
#
# The tuning comparison: bench/peers/peer_objective.json is the peers' objective as a gaintune
# problem; `gaintune tune` runs its tuners (GT_NELDERMEAD: the textbook Nelder-Mead from the
# peers' simplex, as SciPy; LN_NELDERMEAD: NLopt's variant; GN_CRS2_LM) and the tuner's own wall
# time (result.json tuning.wall_time_s, no file writing) is compared with the peers' loops.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
build=${1:-$root/build-bench}
reps=${2:-9}
cpu=${GAINTUNE_BENCH_CPU:-1}
out=$root/bench/out/peers
mkdir -p "$out"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
pin=""
if command -v taskset >/dev/null 2>&1; then pin="taskset -c $cpu"; fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

if [ "${REPORT_ONLY:-0}" != 1 ]; then
echo "running gaintune_micro_bench ($reps repetitions)..." >&2
$pin "$build/gaintune_micro_bench" --benchmark_repetitions="$reps" \
  --benchmark_report_aggregates_only=true --benchmark_format=json >"$out/gaintune.json"
$pin "$build/gaintune_micro_bench" --problem "$here/peer_objective.json" --benchmark_filter='evaluate_candidate' \
  --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true --benchmark_format=json \
  >"$out/gaintune_peer_objective.json"
echo "running gaintune tune on the peers' objective (5 runs per tuner)..." >&2
# One tuner per run: the job runs its designs' pipelines at once, and on one pinned core three
# tuners would share it, each one's wall time counting the others'.
for i in 1 2 3 4 5; do
  for design in nelder_mead_standard nelder_mead crs2; do
    $pin "$build/gaintune" tune "$here/peer_objective.json" --design "$design" --out "$tmp/run${i}_$design" \
      --quiet >/dev/null
  done
done
/usr/bin/python3 - "$tmp" >"$out/gaintune_tune.json" <<'PY'
import json, os, statistics, sys
runs = sorted(d for d in os.listdir(sys.argv[1]) if d.startswith("run"))
res = {}
for r in runs:
    for d in json.load(open(os.path.join(sys.argv[1], r, "result.json")))["designs"]:
        t = d.get("tuning")
        if not t:
            continue
        e = res.setdefault(d["name"], {"algorithm": t["algorithm"], "wall_time_s": []})
        e["wall_time_s"].append(t["wall_time_s"])
        e["evaluations"] = t["evaluations"]
        e["objective"] = d["requirements"]["objective"]
        e["K"] = d["K"][0]
for e in res.values():
    e["median_wall_time_s"] = statistics.median(e["wall_time_s"])
json.dump(res, sys.stdout, indent=1)
PY
echo "running scipy_peer.py..." >&2
$pin /usr/bin/python3 "$here/scipy_peer.py" "$reps" >"$out/scipy.json"
echo "running octave_peer.m..." >&2
$pin octave --no-gui --quiet "$here/octave_peer.m" "$reps" 2>/dev/null | grep '^{' >"$out/octave.json"
echo "running the nonlinear 10 s scenario (gaintune CVODE, scipy_hybrid_peer.py)..." >&2
$pin "$build/gaintune_micro_bench" --problem "$here/nonlinear_bump.json" --scenario bump --design skyhook \
  --benchmark_filter='simulate_cvode_plant_all_rows' --benchmark_repetitions="$reps" \
  --benchmark_report_aggregates_only=true --benchmark_format=json >"$out/gaintune_nonlinear.json"
"$build/gaintune" simulate "$here/nonlinear_bump.json" --out "$tmp/nonlinear" >/dev/null
cp "$tmp/nonlinear/simulation.json" "$out/gaintune_nonlinear_simulation.json"
$pin /usr/bin/python3 "$here/scipy_hybrid_peer.py" "$reps" >"$out/scipy_hybrid.json"
fi

/usr/bin/python3 - "$out" "$cpu" <<'PY'
import json, os, platform, sys
out, cpu = sys.argv[1], sys.argv[2]
unit = {"us": 1e-6, "ms": 1e-3, "ns": 1e-9, "s": 1.0}
def medians(path, key="real_time"):
    g = json.load(open(path))
    return g, {b["run_name"]: b[key] * unit[b["time_unit"]] for b in g["benchmarks"] if b.get("aggregate_name") == "median"}
g, med = medians(os.path.join(out, "gaintune.json"))
_, cpu_med = medians(os.path.join(out, "gaintune.json"), "cpu_time")
_, pmed = medians(os.path.join(out, "gaintune_peer_objective.json"))
tn = json.load(open(os.path.join(out, "gaintune_tune.json")))
s = json.load(open(os.path.join(out, "scipy.json")))
o = json.load(open(os.path.join(out, "octave.json")))
def fmt(x):
    if x is None: return "-"
    if x >= 1: return "%.2f s" % x
    if x >= 1e-3: return "%.2f ms" % (x * 1e3)
    return "%.1f us" % (x * 1e6)
def ratio(a, b):
    return "-" if a is None or b is None else "%.1fx" % (a / b)
rows = [
    ("exact simulation, 10 s road step, y only (gaintune: selective path; peers: precomputed propagators with doubling)",
     med.get("simulate_exact_road_step"), s.get("simulate_exact_output"), o.get("simulate_exact_output")),
    ("the same, peers in the modal form (one row of V exp(L t) V^-1 z0; the peers of earlier runs)",
     med.get("simulate_exact_road_step"), s.get("simulate_exact_output_modal"), o.get("simulate_exact_output_modal")),
    ("exact simulation, every state and output (peers: propagators with doubling, all 5 states)",
     med.get("simulate_exact_full_state"), s.get("simulate_exact_road_step"), o.get("simulate_exact_road_step")),
    ("exact simulation, every state against lsim", med.get("simulate_exact_full_state"), s.get("simulate_exact_lsim"), o.get("simulate_exact_lsim")),
    ("ODE solver, rtol 1e-10 (CVODE BDF, y only / Radau / lsode)", med.get("simulate_cvode_road_step"),
     s.get("simulate_ode_road_step"), o.get("simulate_ode_road_step")),
    ("LQR (5 states)", med.get("lqr"), s.get("lqr"), o.get("lqr")),
    ("pole placement", med.get("place"), s.get("place"), o.get("place")),
    ("one evaluation of the peers' objective J", pmed.get("evaluate_candidate"), s.get("objective_evaluation"), o.get("objective_evaluation")),
]
nm = tn.get("nelder_mead_standard", {})
rows.append(("2000-evaluation Nelder-Mead tuning run (gaintune GT_NELDERMEAD, the peers' simplex; Octave: fminsearch)",
             nm.get("median_wall_time_s"), s.get("tune_nelder_mead_2000"), o.get("tune_nelder_mead_2000")))
load = os.getloadavg()
print("# gaintune against SciPy and GNU Octave, one run\n")
print("Machine: %s, %d CPUs, load average at the end %.1f / %.1f / %.1f (1/5/15 min). "
      "Medians of repetitions, wall time, one core (taskset -c %s), one BLAS thread.\n"
      % (platform.processor() or platform.machine(), os.cpu_count(), *load, cpu))
print("gaintune: Google Benchmark %s; SciPy %s (NumPy %s); Octave %s + control %s.\n"
      % (g["context"].get("library_version", "1.7"), s["version"], s["numpy"], o["version"], o["control"]))
print("| kernel | gaintune | SciPy | Octave | SciPy / gaintune | Octave / gaintune |")
print("|---|---:|---:|---:|---:|---:|")
for label, a, b, c in rows:
    print("| %s | %s | %s | %s | %s | %s |" % (label, fmt(a), fmt(b), fmt(c), ratio(b, a), ratio(c, a)))
print("\nTuning on the peers' objective (J = settling + 0.1 rebound of y, paper K gives %.4f; %s):\n"
      % (s["checks"]["objective_paper_K"], "bench/peers/peer_objective.json"))
print("| tuner | evaluations | best J | wall time (median of 5) | SciPy NM time / this |")
print("|---|---:|---:|---:|---:|")
for name in ("nelder_mead_standard", "nelder_mead", "crs2"):
    e = tn.get(name)
    if e:
        print("| gaintune %s (%s) | %d | %.6f | %s | %s |" % (name, e["algorithm"], e["evaluations"], e["objective"],
              fmt(e["median_wall_time_s"]), ratio(s["tune_nelder_mead_2000"], e["median_wall_time_s"])))
print("| SciPy minimize(Nelder-Mead), same simplex | %d | %.6f | %s | 1.0x |"
      % (s["tune_nelder_mead_2000_nfev"], s["tune_nelder_mead_2000_best"], fmt(s["tune_nelder_mead_2000"])))
print("| Octave fminsearch, its own simplex | %d | %.6f | %s | %s |"
      % (o["tune_nelder_mead_2000_nfev"], o["tune_nelder_mead_2000_best"], fmt(o["tune_nelder_mead_2000"]),
         ratio(s["tune_nelder_mead_2000"], o["tune_nelder_mead_2000"])))
shown = {"simulate_exact_road_step", "simulate_exact_full_state", "simulate_cvode_road_step", "lqr", "place"}
print("\nOther gaintune kernels (problems/kubota-m110x.json): " + ", ".join("%s %s" % (k, fmt(v)) for k, v in med.items()
      if k not in shown) + ".")
ex, cv = med["simulate_exact_road_step"], med["simulate_cvode_road_step"]
REF_SCIPY_EXACT, REF_SCIPY_NM = 0.20e-3, 0.54  # REFERENCE.md section 7
print("\nTargets (issue 6):\n")
print("- exact road step <= 20 us (REFERENCE.md: SciPy 0.20 ms / 10): %s (%s; %s faster than SciPy's y-only kernel in this run)."
      % ("met" if ex <= 20e-6 else "MISSED by %.1fx" % (ex / 20e-6), fmt(ex), ratio(s.get("simulate_exact_output"), ex)))
print("- CVODE <= 0.5 ms: %s (%s at rtol 1e-10)." % ("met" if cv <= 0.5e-3 else "MISSED by %.0fx" % (cv / 0.5e-3), fmt(cv)))
ev = pmed.get("evaluate_candidate")
print("\nTargets (issue 16):\n")
print("- objective evaluation in a tuning loop <= 12 us and >= 20x the SciPy peer in the same run: %s, %s (%s SciPy's %s)."
      % (fmt(ev), "met" if ev <= 12e-6 and s["objective_evaluation"] / ev >= 20 else "MISSED",
         ratio(s["objective_evaluation"], ev), fmt(s["objective_evaluation"])))
print("- exact engine, 10 s road step, selective path <= 10 us: %s (%s)." % ("met" if ex <= 10e-6 else "MISSED by %.1fx" % (ex / 10e-6), fmt(ex)))
print("- the SciPy peer's exact simulation at least as fast as REFERENCE.md's 0.20 ms: %s (%s)."
      % ("met" if s["simulate_exact_road_step"] <= REF_SCIPY_EXACT else "MISSED", fmt(s["simulate_exact_road_step"])))
J = s["tune_nelder_mead_2000_best"]
for name in ("nelder_mead_standard", "crs2"):
    e = tn.get(name)
    if not e:
        continue
    t = e["median_wall_time_s"]
    same_run = s["tune_nelder_mead_2000"] / t
    vs_ref = REF_SCIPY_NM / t
    better = e["objective"] <= J
    print("- 2000-evaluation run >= 10x faster than SciPy's Nelder-Mead with an equal or better J, %s (%s): "
          "%.0fx faster than SciPy in this run, %.1fx against REFERENCE.md's 0.54 s; J %.6f %s SciPy's %.6f (%+.1e relative): %s."
          % (name, e["algorithm"], same_run, vs_ref, e["objective"], "<=" if better else ">", J,
             (e["objective"] - J) / J,
             "met" if better and same_run >= 10 and vs_ref >= 10 else
             ("met in this run, not against REFERENCE.md's time" if better and same_run >= 10 else
              ("faster but J worse" if same_run >= 10 else "MISSED"))))
_, nl = medians(os.path.join(out, "gaintune_nonlinear.json"))
nls = json.load(open(os.path.join(out, "gaintune_nonlinear.json")))
steps = [b["steps"] for b in nls["benchmarks"] if b.get("aggregate_name") == "median"][0]
gsc = json.load(open(os.path.join(out, "gaintune_nonlinear_simulation.json")))["designs"][0]["scenarios"]["bump"]
h = json.load(open(os.path.join(out, "scipy_hybrid.json")))
gt = nl["simulate_cvode_plant_all_rows"]
print("\nNonlinear 10 s scenario (issue 14; bench/peers/nonlinear_bump.json: tyre lift-off, bump stops and a saturating "
      "actuator; rtol %g, atol %g absolute on every state; every state on the 1 ms grid):\n" % (h["rtol"], h["atol"]))
print("| engine | median | steps / RHS evaluations | restarts | airborne | on the stops | time / gaintune |")
print("|---|---:|---:|---:|---:|---:|---:|")
print("| gaintune CVODE (BDF, analytic Jacobian per mode, root finding) | %s | %d steps | %d switches | %.6f s | %.6f s | 1.0x |"
      % (fmt(gt), steps, gsc["element_switches"] + gsc["saturation_switches"], gsc["airborne_time_s"], gsc["time_on_stop_s"]))
for name, m in h["methods"].items():
    print("| SciPy solve_ivp %s, events, constant Jacobian per mode | %s | %d RHS | %d segments | %.6f s | %.6f s | %s |"
          % (name, fmt(m["median_s"]), m["nfev"], m["segments"], m["airborne_time_s"], m["time_on_stop_s"],
             ratio(m["median_s"], gt)))
fastest = h["methods"][h["fastest"]]["median_s"]
print("\nTargets (issue 14): CVODE on the nonlinear 10 s scenario >= 50x faster than SciPy solve_ivp (its fastest method, %s): "
      "%s (%s); at most 1 ms: %s (%s)." % (h["fastest"], "met" if fastest / gt >= 50 else "MISSED", ratio(fastest, gt),
                                            "met" if gt <= 1e-3 else "MISSED by %.1fx" % (gt / 1e-3), fmt(gt)))
print("\nCPU-time medians of gaintune (the wall-time ones above include waiting when the machine is busy): "
      + ", ".join("%s %s" % (k, fmt(v)) for k, v in cpu_med.items()) + ".")
PY

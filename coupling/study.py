"""`crater study`: a scene run at several values of its keys, the answer against its cost.

    crater study SCENE --vary KEY=V1,V2,... [--vary ...] [--set KEY=VALUE ...] [-o DIR]

Each variant (the product of the --vary lists, the first list slowest) is a `crater run`
of its own process, in DIR/vNN/, so that its wall time and peak memory are its own; a study
started again in the same DIR resumes, running only the variants without a finished
summary. Before the first variant runs, the study prints its estimated time: the cheapest
variant is built and stepped, the others scaled by particles x steps (estimate_study); the
progress bar runs over those estimated seconds. DIR receives:
- study.json: the scene, the lists and the fixed --set values (what makes DIR this study);
- study.csv: a row per variant: the varied values, status, particles, far-field nodes,
  steps, wall time, its estimate, peak memory and every number of its summary;
- study.md: the table, and for a size key (sph.spacing, far_field.element_size) varied
  alone, each quantity's Richardson extrapolation and GCI (coupling/convergence.py) with
  what halving its error would cost;
- study_QUANTITY.png (each quantity against the varied key, with its extrapolation) and
  study_cost.png (estimated error against wall time, log-log, the Pareto front marked).
Field output (VTU, XDMF) is off in the variants unless --set run.field_output=true.
"""
import csv
import itertools
import json
import math
import os
import subprocess
import sys
import time

from core.errors import RunUnstable, SceneError

from .convergence import cost_exponent, cost_to_halve_error, pareto_front, richardson

#: keys that are a discretisation size h (a study over one of them is a convergence study)
SIZE_KEYS = ("sph.spacing", "far_field.element_size")
#: summary numbers reported per variant, before the receivers' PPVs
QUANTITIES = ("crater_depth", "energy_error", "momentum_error")


def parse_vary(texts):
    """['KEY=V1,V2', ...] -> [(KEY, [V1, V2]), ...] (values kept as TOML text)."""
    out = []
    for text in texts:
        key, sep, values = text.partition("=")
        vals = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key.strip() or not vals:
            raise SceneError(f"--vary {text}: expected KEY=V1,V2,...")
        if any(k == key.strip() for k, _ in out):
            raise SceneError(f"--vary {key.strip()}: given twice")
        out.append((key.strip(), vals))
    if not out:
        raise SceneError("study: needs at least one --vary KEY=V1,V2,...")
    return out


def variants(vary):
    """The product of the lists: [{KEY: VALUE, ...}, ...], the first key slowest."""
    keys = [k for k, _ in vary]
    return [dict(zip(keys, combo)) for combo in itertools.product(*(v for _, v in vary))]


def _overrides(values, fixed):
    """The --set values of a variant: the fixed ones, then its varied ones."""
    return list(fixed) + [f"{key}={v}" for key, v in values.items()]


def check_variants(scene_path, vary, fixed):
    """Validate the scene at every variant before anything runs (SceneError naming the
    variant); the validated scenes."""
    from .scene import load_scene
    scenes = []
    for k, values in enumerate(variants(vary)):
        try:
            scenes.append(load_scene(scene_path, _overrides(values, fixed)))
        except SceneError as err:
            raise SceneError(f"variant {k} ({_label(values)}): {err}") from None
    return scenes


def predicted_size(scene):
    """(n, steps): what a run's cost grows with, before anything is built. n: the particles,
    or, without particles, (1 / element size)^dim; steps: to end_time at eq. (19)'s
    dt = C_CFL h / c, c the fastest body material's P-wave speed (the far field's, its step
    following the element size, without particles). Only ratios between variants are
    used."""
    from .bodies import fill_body
    from .far_field import far_field_material
    from .materials import resolve_materials
    materials = resolve_materials(scene)
    end, dim = scene.run.end_time, scene.dimension
    if scene.bodies:
        n = sum(len(fill_body(b, dim, scene.sph.spacing)[0]) for b in scene.bodies)
        c = max(math.sqrt(materials[b.material].p_wave_modulus / materials[b.material].density)
                for b in scene.bodies)
        return n, end * c / (scene.run.cfl * scene.sph.smoothing_ratio * scene.sph.spacing)
    m = far_field_material(scene, materials)
    size = scene.far_field.element_size or scene.sph.spacing
    return size ** -dim, end * math.sqrt(m.p_wave_modulus / m.density) / size


def estimate_study(scenes):
    """(seconds per variant, how they were found). The two variants of least predicted
    work (predicted_size) are built and stepped (report.measure_step_cost); the build and
    a step each cost a + b n, fitted through the two. Each variant's process also starts
    Python and loads the compiled kernels (the first step here). A lower bound where an
    impact shrinks the step."""
    from .build import build_simulation
    from .report import measure_step_cost
    sizes = [predicted_size(sc) for sc in scenes]
    order = sorted(range(len(scenes)), key=lambda k: sizes[k][0] * sizes[k][1])
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import coupling.cli, coupling.build"], check=False)
    start = time.perf_counter() - t0
    measured = []   # (n, build [s], step [s], steps per predicted step)
    for k in order[:2]:
        t0 = time.perf_counter()
        sim = build_simulation(scenes[k])
        build = time.perf_counter() - t0
        t0 = time.perf_counter()
        sim.step()
        if not measured:
            start += time.perf_counter() - t0      # loading the kernels: once per process
        per_step, steps = measure_step_cost(sim, warmup=0)
        measured.append((sizes[k][0], build, per_step, steps / sizes[k][1]))
        del sim

    def linear(col):
        (n0, *r0), (n1, *r1) = measured[0], measured[-1]
        y0, y1 = r0[col], r1[col]
        b = max(y1 - y0, 0.0) / (n1 - n0) if n1 > n0 else 0.0
        return max(y0 - b * n0, 0.0), b
    (ab, bb), (a, b), ratio = linear(0), linear(1), measured[0][3]
    seconds = [start + ab + bb * n + ratio * predicted * (a + b * n) for n, predicted in sizes]
    how = (f"{len(measured)} variants built and stepped here: a step {1e3 * a:.3g} ms + "
           f"{1e6 * b:.3g} us x n, a build {ab:.1f} s + {1e3 * bb:.3g} ms x n, {start:.1f} s "
           "to start")
    return seconds, how


def _label(values):
    return ", ".join(f"{k}={v}" for k, v in values.items())


def _run_variant(scene_path, values, fixed, outdir):
    """Run one variant as `crater run` in a process of its own; (exit code, wall [s], peak
    resident memory [MiB] as wait4 reports it: at least the study process's own, which a
    spawned child starts from; a finished run's summary has its own, which _row takes)."""
    sets = ["run.field_output=false"] + _overrides(values, fixed)
    # --overwrite: a variant run again (it did not finish) clears what its last try left
    cmd = [sys.executable, "-m", "coupling", "run", scene_path, "-o", outdir, "--overwrite",
           "--quiet"] + [a for s in sets for a in ("--set", s)]
    t0 = time.perf_counter()
    with open(outdir + ".log", "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(proc.pid, 0)   # this child's own rusage
    # reaped here, so Popen must not think it still runs (it would warn and reap again)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, time.perf_counter() - t0, usage.ru_maxrss / 1024.0


def _done(outdir):
    path = os.path.join(outdir, "summary.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        summary = json.load(f)
    return summary if summary.get("status") == "done" else None


def run_study(scene_path, vary, fixed, outdir, progress=True):
    """Run (or resume) the study; returns the rows of study.csv. Raises SceneError when a
    variant is invalid or DIR holds another study."""
    manifest = {"scene": os.path.abspath(scene_path), "vary": [[k, list(v)] for k, v in vary],
                "set": list(fixed)}
    path = os.path.join(outdir, "study.json")
    if os.path.exists(path):
        with open(path) as f:
            if json.load(f) != manifest:
                raise SceneError(f"{outdir}: holds another study (study.json differs); "
                                 "choose another -o")
    elif os.path.isdir(outdir) and os.listdir(outdir):
        raise SceneError(f"{outdir}: exists and is not a study folder; choose another -o")
    scenes = check_variants(scene_path, vary, fixed)   # before anything is written
    os.makedirs(outdir, exist_ok=True)
    with open(path, "w") as f:
        json.dump(manifest, f, indent=2)
    todo = variants(vary)
    pending = [k for k in range(len(todo))
               if not (_done(_vdir(outdir, k)) and os.path.exists(_vdir(outdir, k) + ".json"))]
    estimate = dict.fromkeys(pending, 0.0)
    if pending:
        try:
            seconds, how = estimate_study([scenes[k] for k in pending])
        except RunUnstable as err:
            seconds, how = [0.0] * len(pending), f"not measured: {err}"
        estimate = dict(zip(pending, seconds))
        print(f"study: {len(pending)} of {len(todo)} variants to run, estimated at least "
              f"{_duration(sum(seconds))} ({how}):", flush=True)
        for k in pending:
            print(f"  v{k:02d} {_label(todo[k])}: {_duration(estimate[k])}", flush=True)
    bar = None
    if progress:
        from tqdm import tqdm
        # over the estimated seconds of the variants to run, so that its rate and ETA are
        # the study's, not an average over unequal variants
        bar = tqdm(total=round(sum(estimate.values())), unit="s est.", dynamic_ncols=True)
    rows = []
    for k, values in enumerate(todo):
        vdir = _vdir(outdir, k)
        meta_path = vdir + ".json"
        if k not in estimate:
            with open(meta_path) as f:
                meta = json.load(f)
            summary = _done(vdir)
        else:
            if bar is not None:
                bar.set_postfix_str(_label(values))
            code, wall, memory = _run_variant(scene_path, values, fixed, vdir)
            meta = {"exit_code": code, "process_seconds": wall, "peak_memory_mib": memory,
                    "estimated_seconds": estimate[k]}
            with open(meta_path, "w") as f:
                json.dump(meta, f)
            summary = _done(vdir)
            if bar is not None:
                bar.update(round(estimate[k]))
        rows.append(_row(k, values, meta, summary, vdir))
    if bar is not None:
        bar.close()
    write_outputs(outdir, vary, rows)
    return rows


def _vdir(outdir, k):
    return os.path.join(outdir, f"v{k:02d}")


def _duration(seconds):
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def _row(k, values, meta, summary, vdir):
    row = {"variant": f"v{k:02d}", **values,
           "status": "done" if summary is not None else _status(meta["exit_code"], vdir),
           "peak_memory_mib": round(meta["peak_memory_mib"], 1),
           "process_seconds": round(meta["process_seconds"], 2),
           "estimated_seconds": round(meta.get("estimated_seconds", float("nan")), 2)}
    if summary is None:
        return row
    row.update({key: summary[key] for key in ("particles", "fem_nodes", "steps", "wall_time_s")})
    if "peak_memory_mib" in summary:   # the run's own (wait4's can carry the study's)
        row["peak_memory_mib"] = round(summary["peak_memory_mib"], 1)
    for q in QUANTITIES:
        row[q] = summary.get(q)
    for name, v in summary.get("ppv", {}).items():
        row[f"ppv_{name}"] = v
    return row


def _status(code, vdir):
    return {2: "invalid", 3: "unstable", 130: "interrupted", 143: "interrupted"}.get(
        code, f"failed (exit {code}, {vdir}.log)")


def numeric_columns(rows):
    """The answers (crater depth, PPVs; not the budgets' errors, which are no answer to
    converge) that every finished row has as a number."""
    done = [r for r in rows if r["status"] == "done"]
    if not done:
        return []
    cols = [c for c in done[0] if c == "crater_depth" or c.startswith("ppv_")]
    return [c for c in cols if all(isinstance(r.get(c), (int, float)) for r in done)]


def write_outputs(outdir, vary, rows):
    """study.csv, study.md and the plots."""
    columns = []
    for r in rows:
        columns += [c for c in r if c not in columns]
    with open(os.path.join(outdir, "study.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(outdir, "study.json")) as f:
        scene = os.path.basename(json.load(f)["scene"])
    lines = [f"# Study of {scene}", "", "| " + " | ".join(columns) + " |",
             "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(r.get(c, "")) for c in columns) + " |" for r in rows]
    lines += [""] + convergence_lines(vary, rows)
    with open(os.path.join(outdir, "study.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    plot_study(outdir, vary, rows)


def _cell(v):
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _size_study(vary, rows):
    """(key, [(h, row), ...]) when one size key alone is varied, else None."""
    if len(vary) != 1 or vary[0][0] not in SIZE_KEYS:
        return None
    key = vary[0][0]
    runs = [(float(r[key]), r) for r in rows if r["status"] == "done"]
    return key, sorted(runs, key=lambda t: t[0])


def convergence_lines(vary, rows):
    """The convergence section of study.md: per quantity, its extrapolation, GCI and the
    cost of halving the error; or why there is none."""
    study = _size_study(vary, rows)
    if study is None:
        return ["No convergence analysis: it needs one size key (" + ", ".join(SIZE_KEYS)
                + ") varied alone; the table above is a sensitivity study."]
    key, runs = study
    if len({h for h, _ in runs}) < 3:
        return [f"No convergence analysis: it needs three finished runs at distinct {key}."]
    h = [x for x, _ in runs]
    wall = [r["process_seconds"] for _, r in runs]
    k = cost_exponent(h, wall)
    out = [f"## Convergence in {key}", "",
           f"Richardson extrapolation from the three finest runs ({', '.join(f'{x:g}' for x in h[:3])};"
           f" Celik et al. 2008, GCI with safety factor 1.25). The whole run (build and steps) grows in "
           f"wall time as {key}^-{k:.2f}.", ""]
    for q in numeric_columns(rows):
        conv = richardson(h, [r[q] for _, r in runs])
        finest = runs[0][1]
        if math.isnan(conv.order):
            out.append(f"- **{q}** = {conv.f[0]:.4g}: " + "; ".join(conv.warnings) + ".")
            continue
        cost = finest["process_seconds"]
        sentence = (f"- **{q}** = {conv.f[0]:.4g} +- {conv.error_bar:.2g} (GCI {100 * conv.gci:.1f}%;"
                    f" extrapolated {conv.extrapolated:.4g}, observed order {conv.order:.2f}); the"
                    f" finest run ({key} = {h[0]:g}) took {cost:.0f} s; halving its error would cost"
                    f" about {cost_to_halve_error(conv, cost, k):.0f} s")
        if conv.warnings:
            sentence += ". Not an error bar: " + "; ".join(conv.warnings)
        out.append(sentence + ".")
    return out


def plot_study(outdir, vary, rows):
    """Each quantity against the first varied key; the error-cost plane of a size study."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    key = vary[0][0]
    done = [r for r in rows if r["status"] == "done"]
    try:
        xs = [float(r[key]) for r in done]
    except ValueError:
        return
    study = _size_study(vary, rows)
    errors = {}
    for q in numeric_columns(rows):
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(xs, [r[q] for r in done], "o-", label=q)
        if study is not None and len({h for h, _ in study[1]}) >= 3:
            conv = richardson([h for h, _ in study[1]], [r[q] for _, r in study[1]])
            if not math.isnan(conv.order):
                ax.axhline(conv.extrapolated, ls="--", color="k",
                           label=f"extrapolated (order {conv.order:.2f})")
                errors[q] = [(r["process_seconds"], conv.error_of(r[q])) for _, r in study[1]]
        ax.set_xlabel(f"{key} (in the scene's units)")
        ax.set_ylabel(q)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(outdir, f"study_{q}.png"), dpi=100)
        plt.close(fig)
    if errors:
        fig, ax = plt.subplots(figsize=(6, 4))
        for q, pts in errors.items():
            pts = [(c, e) for c, e in pts if e > 0]
            if not pts:
                continue
            line, = ax.loglog([c for c, _ in pts], [e for _, e in pts], "o", label=q)
            front = [pts[i] for i in pareto_front(pts)]
            ax.loglog([c for c, _ in front], [e for _, e in front], "-", color=line.get_color())
        ax.set_xlabel("wall time of the run, build included [s]")
        ax.set_ylabel("error against the extrapolation")
        ax.set_title("Error against cost (lines: Pareto fronts)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(outdir, "study_cost.png"), dpi=100)
        plt.close(fig)

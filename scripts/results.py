#!/usr/bin/env python3
"""Writes docs/results.md from the recorded runs, and the README's headline table from
their data; nothing in either is typed.

  scripts/results.py

Each section comes from one folder that scripts/record (or scripts/thesis-suite) wrote: its
run.txt gives the command, commit, device, start and duration, its report.md (frameless
bench) or output.md (any other command) the tables. A folder that is not there yet is
listed as not recorded. The headline rows are computed from the folders' results.json."""
import json
import os
import re
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
DOCS = "docs"

# (anchor, title, folder, what it is); in this order in docs/results.md.
SECTIONS = [
    ("equal-time", "Frameless against framed rendering at equal GPU time", "docs/equal-time", "What the user sees at 60 Hz when the camera moves in world time and every method is charged its measured GPU time, against the whole framed frame and the strongest framed baselines: smaller images upscaled and VTK's own policy (issues: equal time, strongest baseline)."),
    ("defaults", "Defaults: each way of reading the table and the volume", "docs/defaults", "The framed ray caster with every transfer-function table (`--lut`) and volume memory (`--volume-memory`) the volume allows against what `auto` resolves to on this device, renders interleaved (issue: equal error, item 4)."),
    ("lavapipe-newer", "Mesa's newer lavapipe against the installed one", "docs/lavapipe-newer", "The framed ray caster's ns a sample under lavapipe of Mesa 25.0.7 (Debian bookworm-backports) and of the installed Mesa 22.3.6, in turns, the Rust CPU kernel as the host's drift, the images compared (`scripts/lavapipe-newer`; issue: equal error, item 5)."),
    ("ceiling", "The ray march against a plain Rust CPU kernel", "docs/ceiling", "The framed ray caster's `raycast` stage on lavapipe beside the same march as a Rust CPU kernel (`cpu_march`: eight rays in lock step, AVX2 and FMA, both cores), the same samples: ns a sample of each (issue: equal error, item 5)."),
    ("classification", "Post-classified against pre-integrated, fixed and adaptive steps", "docs/classification", "The framed ray caster's GPU time and error at steps of 0.5 to 4 voxels, each sample classified (post) or each step's segment pre-integrated (`raycast.classification`), with fixed and adaptive steps (`raycast.adaptive`), against a framed image at step 1/8, through the default transfer function and a thin shell; the front of time against error marked (issue: equal error, items 1 and 2 and its second goal)."),
    ("budget", "The time budget held", "docs/budget", "`--budget-ms` on the frameless loop: the iteration's GPU time against the budget after the controller's first 10 iterations, static and rotating, the volume filling the view (issue: equal time, item 3)."),
    ("equal-error", "The framed ray caster against VTK's at equal error", "docs/equal-error", "Each renderer's full-quality image scored against its own converged image of the same camera (VTK at sample distance 1/8, ours at step 1/8 pre-integrated), and the cheapest of our configurations (step, classification, adaptive steps) at least as accurate as VTK's, with the front of time against error (`scripts/peer-vtk --equal-error`, `frameless bench --only equal_error --peer`; issue: equal error, item 3)."),
    ("peer-vtk", "The framed ray caster against VTK's", "docs/peer/vtk", "The same volume, transfer function, camera, image size and sample distance rendered by frameless and by VTK's ray casters, side by side in one run (`scripts/peer-vtk`)."),
    ("bench-commits", "The ray caster's changes, commit by commit", "docs/bench/commits", "The framed ray caster and the frameless stages at each commit of a series, each built and timed side by side in one run with the commits taking turns (`scripts/bench-commits`): what each change cost or saved on this machine (issue: VTK, item 3)."),
    ("bench-paired", "The ray caster's changes, each paired with the commit before the series", "docs/bench/paired", "The framed ray caster at each commit of a series rendering at the same time as the series' first commit, one llvmpipe thread and one CPU each (`scripts/bench-commits --paired`): on a host whose speed drifts between runs, the ratio of two processes that share its moments (issue: VTK, item 3)."),
    ("subgroups", "SIMD utilisation at every delivered subgroup width", "docs/subgroups", "The sampling distributions at each width the device delivers, one child process per width, and beside them warps modelled at 4 to 64 lanes (`sampler.model_lanes`), the 32-lane ones set against the thesis' Table 5.5."),
    ("workgroups-16", "Workgroup sizes at 16 lanes", "docs/workgroups-16-lanes", "The sampling kernel's workgroup sizes at lavapipe's 16-lane width (`LP_NATIVE_VECTOR_WIDTH=512`), bucky at the thesis' size."),
    ("motion", "Motion: the thesis' loop against predictive tiling and reprojection", "docs/motion", "While and after the camera moves, the volume filling the view: the thesis' loop, the tree updated toward the new view before it is sampled (`--predict`), the deep buffer's samples moved with the camera (`--reproject`), and both (issue: motion)."),
    ("adaptation", "Tree adaptation after a shift (Table 5.8, measured by the tiling's error)", "docs/adaptation", "How fast the 2-d tree adapts after a sudden and a gradual shift, on every data set, by the variance its tiles leave unresolved in the framed image, with the smallest tile and the operations per iteration as parameters (issue: motion, item 3)."),
    ("stream-render", "The full-size chameleon streamed, framed", "docs/stream/chameleon-render", "`frameless render` of the chameleon at the thesis' size (1024x1024x1080 uint16, 2.2 GB, generated), larger than lavapipe's 2 GiB heap, its 32^3 bricks streamed into an atlas of up to four storage buffers as the rays need them (issue: out of core, items 2 and 4): `stream` holds the passes, the first image's and the complete image's GPU time, the bricks uploaded and what is still missing."),
    ("stream-run", "The full-size chameleon streamed, frameless", "docs/stream/chameleon-run", "`frameless run` of the same volume: the bricks come in as the samples need them, at most `raycast.upload_mb` an iteration; `stream_complete_iteration` is the first iteration whose samples missed no brick and `stream_complete_gpu_ms` the GPU time up to its end, `stream_last_iteration` what the last iteration still missed, `stage_ms.stream` what the uploads cost."),
    ("stream-nifti", "The full-size chameleon streamed from a NIfTI file", "docs/stream/chameleon-nifti", "`scripts/stream-from-nifti`: the same chameleon written out by `frameless export` as an uncompressed NIfTI-1 file (2.2 GB) and run streamed from it (`volume_mapped`: its voxels read where they lie in the file, not held in memory), beside the same volume generated in memory, with the arguments of the run above: the bricks it uploaded, when every brick its samples needed was in, and the file's last frame against the generated one's (`compare.json`; 100 dB: every pixel equal)."),
    ("stream-mri", "A real MRI streamed, framed", "docs/stream/ch2-render", "`frameless render` of the MNI ch2 head (181x217x181 uint8, in `tests/data`) in bricks with an atlas of 32 MiB (240 slots for its 252 bricks), so that it is streamed: the same image as with every brick resident (`frameless compare` against that render: 100 dB, every pixel equal; `tests/stream_gpu.rs` checks it bit for bit on other volumes)."),
    ("scaling", "Scaling past one device, simulated from measured costs", "docs/scaling", "`frameless bench --only scaling`: sort-first and sort-last at 1 to 64 devices, predicted from this device's measured per-leaf and per-brick costs; the plan it backs is [scaling.md](scaling.md) (issue: out of core, item 5)."),
    ("sort-last", "Sort-last over MPI, measured", "docs/sort-last", "`scripts/sort-last`: `mpirun -np 2` and `-np 4` of `frameless render --distributed sort-last` (each rank its own lavapipe device, its part of a k-d split of the voxels and a halo; binary swap) against one device, on the full-size chameleon without early termination; then, every device one thread, each MPI run's time against `frameless bench --only sort_last`'s prediction from every part rendered alone and the link the run measured (issue: MPI, items 2, 4 and 5)."),
    ("sort-first", "Sort-first over MPI, measured", "docs/sort-first", "`scripts/sort-first`: `mpirun -np 2` and `-np 4` of `frameless run --distributed sort-first` (each rank its own lavapipe device and the whole volume, a run of the tree's leaves; rank 0 gathers the samples and makes the image) against one device's `frameless run`, the camera rotating; then, every device one thread, each MPI run's iteration time against `frameless bench --only sort_first`'s prediction from every rank's share run here and the link the run measured (issue: MPI, items 3, 4 and 5)."),
    ("sort-first-scaling", "Sort-first at 1 to 64 devices, predicted from shares run here", "docs/sort-first-scaling", "`frameless bench --suite thesis --only sort_first` over the link `scripts/sort-first` measured between two ranks of this host (shared memory, not a network): every rank's share of 24 iterations run here at 1 to 8 devices, 16 to 64 from the line fitted to them; the model [docs/sort-first](#sort-first) holds to MPI runs (issue: MPI, item 5)."),
    ("sort-last-scaling", "Sort-last at 1 to 64 devices, predicted from parts rendered here", "docs/sort-last-scaling", "`frameless bench --only sort_last` over the link `scripts/sort-last` measured between two ranks of this host (shared memory, not a network): every part of the real k-d split rendered alone here, the devices taken to render at once, binary swap and the gather over that link; the model [docs/sort-last](#sort-last) holds to MPI runs (issue: MPI, item 5)."),
    ("soak", "The soak", "docs/soak", "`frameless soak`: the frameless loop for a long time under a rotating camera, the 2-d tree verified on the device every 1000 iterations, the iteration counter wrapping half way, memory sampled after the warm-up and at the end (issue: reliability)."),
    ("quick", "The quick suite", "docs/quick", "`frameless bench --suite quick`: every experiment at 192x144, minutes on 2 cores (the test suite runs it too)."),
    ("thesis", "The thesis suite", "docs/thesis", "`frameless bench --suite thesis` at the thesis' sizes (1024x768, 589,824 samples, 1000 iterations a configuration), experiment by experiment (`scripts/thesis-suite`)."),
    ("bench-framed", "Framed rendering, `cargo bench`", "docs/bench/framed", "The framed ray caster per volume, image size and effect."),
    ("bench-frameless", "Frameless, `cargo bench`", "docs/bench/frameless", "The frameless loop at the thesis' configuration, 20 iterations a configuration."),
]

THESIS_EXPERIMENTS = ["phases", "distributions", "ratios", "adaptation", "equal_budget", "pareto", "workgroups", "effects", "filters", "quality"]


def path(*parts):
    return os.path.join(ROOT, *parts)


def run_txt(folder):
    """The fields of a folder's run.txt, or None."""
    f = path(folder, "run.txt")
    if not os.path.exists(f):
        return None
    return dict(line.split(": ", 1) for line in open(f).read().splitlines() if ": " in line)


def provenance(folder, run):
    extra = f"; {run['parts']}" if "parts" in run else ""
    cpu = f" (CPU: {run['cpu']})" if "cpu" in run else ""
    return f"Made by `{run['command'].strip()}` at commit {run['commit']} on {run['device']}{cpu}, started {run['started']}, took {run['duration']}{extra}; all files in [{folder}]({os.path.relpath(folder, DOCS)})."


def report_sections(report, folder):
    """The '## ' sections of a frameless bench report, headings made '#### ', plots linked
    from the folder (relative to docs/)."""
    parts = [p for p in re.split(r"\n(?=## )", report) if p.startswith("## ")]
    rel = os.path.relpath(folder, DOCS)
    out = []
    for part in parts:
        part = re.sub(r"!\[([^\]]*)\]\(([^)/]*)\)", lambda m: f"![{m.group(1)}]({rel}/{m.group(2)})", part)
        out.append("##" + part.strip())
    return "\n\n".join(out)


def output_body(text):
    """A command's Markdown output, its headings pushed below the section's."""
    return re.sub(r"^(#+) ", lambda m: "#" * max(len(m.group(1)) + 2, 4) + " ", text.strip(), flags=re.M)


def section(anchor, title, folder, about):
    head = f'<a id="{anchor}"></a>\n## {title}\n\n{about}\n'
    if anchor == "thesis":
        blocks = []
        for experiment in THESIS_EXPERIMENTS:
            d = f"{folder}/{experiment}"
            run = run_txt(d)
            if run is None or not os.path.exists(path(d, "report.md")):
                blocks.append(f'<a id="thesis-{experiment}"></a>\n### {experiment}\n\nNot recorded yet.')
                continue
            blocks.append(f'<a id="thesis-{experiment}"></a>\n### {experiment}\n\n{provenance(d, run)}\n\n' + report_sections(open(path(d, "report.md")).read(), d))
        return head + "\n" + "\n\n".join(blocks)
    run = run_txt(folder)
    if run is None:
        return head + "\nNot recorded yet.\n"
    body = ""
    if os.path.exists(path(folder, "report.md")):
        body = report_sections(open(path(folder, "report.md")).read(), folder)
    elif os.path.exists(path(folder, "output.md")):
        text = open(path(folder, "output.md")).read()
        try:
            # A command's JSON report (frameless soak --json, say): one row per field.
            value = json.loads(text)
            body = "| field | value |\n|---|---|\n" + "".join(f"| `{k}` | {v if isinstance(v, str) else json.dumps(v)} |\n" for k, v in value.items())
        except ValueError:
            body = output_body(text)
    return head + "\n" + provenance(folder, run) + "\n\n" + body


def experiments(folder):
    f = path(folder, "results.json")
    if os.path.exists(f + ".gz"):
        import gzip
        return json.load(gzip.open(f + ".gz", "rt"))["experiments"]
    return json.load(open(f))["experiments"] if os.path.exists(f) else None


CODE = ["src", "glsl", "build.rs", "Cargo.toml"]


def recorded(link):
    """The commit a headline row's record was made at, and whether the code has changed since
    (a commit after it touches src, glsl, build.rs or Cargo.toml), from the row's link."""
    anchor = re.search(r"#([\w-]+)\)", link).group(1)
    folder = next((f for a, _, f, _ in SECTIONS if a == anchor), None)
    if folder is None and anchor.startswith("thesis-"):
        folder = "docs/thesis/" + anchor[len("thesis-"):]
    run = run_txt(folder) if folder else None
    commits = re.findall(r"\b[0-9a-f]{7,40}\b", run["commit"]) if run and "commit" in run else []
    if not commits:
        return "not recorded by scripts/record"
    made = commits[-1]
    try:
        later = subprocess.run(["git", "rev-list", "--count", f"{made}..HEAD", "--", *CODE], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        last = subprocess.run(["git", "log", "-1", "--format=%h", "--", *CODE], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return f"{made}"
    return f"{made}" if later == "0" else f"{made}; older than the code ({later} commits since change it, the last {last})"


def headline():
    """Rows (what, figure, where) computed from the recorded data."""
    rows = []
    link = lambda anchor: f"[table](docs/results.md#{anchor})"
    phases = experiments("docs/thesis/phases")
    if phases:
        tree = [sum(c["stage_ms"][s]["mean"] for s in ["assess", "sort", "condition", "split_merge"]) / c["iteration_ms"]["mean"] for c in phases["phases"]]
        sort = [c["stage_ms"]["sort"]["mean"] / c["iteration_ms"]["mean"] for c in phases["phases"]]
        rows.append(("Share of a frameless iteration spent on the 2-d tree (assess, our sort, split/merge), 1024x768, 3 data sets x 3 motions (thesis: 31 of 46 ms; recorded before the counting sort)", f"{100 * min(tree):.1f}-{100 * max(tree):.1f}%, the sort {100 * min(sort):.2f}-{100 * max(sort):.2f}%", link("thesis-phases")))
    dist = experiments("docs/thesis/distributions")
    if dist:
        by = {c["configuration"]: c for c in dist["distributions"]}
        if all(k in by for k in ["coherent", "tiles", "random"]):
            ms = lambda k: by[k]["stage_ms"]["sample"]["min"]
            rows.append(("Sampling time, random / coherent distribution, bucky at 8 lanes, by the minima (thesis: 1.62)", f"{ms('random') / ms('coherent'):.2f}x (SIMD utilisation {by['random']['simd_utilisation']:.3f} against {by['coherent']['simd_utilisation']:.3f})", link("thesis-distributions")))
    sweep = experiments("docs/subgroups")
    if sweep and "subgroups" in sweep:
        native = [r for r in sweep["subgroups"]["rows"] if not r.get("modelled")]
        # The children run two sample ratios (the cost model's points): the table's is the suite's.
        base_ratio = max((r.get("ratio", 0) for r in native), default=0)
        native = [r for r in native if r.get("ratio", 0) == base_ratio]
        modelled = [r for r in sweep["subgroups"]["rows"] if r.get("modelled")]
        by = {(r["volume"], r["subgroup_size"], r["distribution"]): r["sample_ms"]["mean"] for r in native}
        widths = sorted({k[1] for k in by})
        volumes = list(dict.fromkeys(r["volume"] for r in native))
        per_volume = [f"{v} " + "/".join(f"{by[(v, n, 'random')] / by[(v, n, 'coherent')]:.2f}" for n in widths) for v in volumes]
        rows.append((f"Sampling time random / coherent at {'/'.join(map(str, widths))} lanes, the widths lavapipe delivers (thesis at 32 lanes: bucky 1.62, jet 5.65, chameleon 1.52)", ", ".join(per_volume), link("subgroups")))
        if modelled:
            # Counted, not timed: warp iterations of modelled 32-lane warps, with utilisation.
            at32 = {(r["volume"], r["distribution"]): r for r in modelled if r["subgroup_size"] == 32}
            cells = []
            for v in dict.fromkeys(r["volume"] for r in modelled):
                if all((v, d) in at32 for d in ["random", "tiles", "coherent"]):
                    w = lambda d: at32[(v, d)]["warp_iterations"]
                    lines = lambda d: at32[(v, d)].get("lines_per_request")
                    read = f"; lines a request {lines('random'):.2f} against {lines('coherent'):.2f}" if lines("random") and lines("coherent") else ""
                    cells.append(f"{v} {w('random') / w('coherent'):.2f} (tiles {w('tiles') / w('coherent'):.2f}; utilisation {at32[(v, 'random')]['simd_utilisation']:.3f} against {at32[(v, 'coherent')]['simd_utilisation']:.3f}{read})")
            if cells:
                rows.append(("Modelled 32-lane warps (counted exactly from every invocation's steps, not timed): warp iterations random / coherent (thesis, measured time at 32 lanes: bucky 1.62, jet 5.65, chameleon 1.52)", ", ".join(cells), link("subgroups")))
        model = sweep["subgroups"].get("cost_model")
        if model and model.get("fitted"):
            # The sample stage's time fitted to warp iterations, lane slots, lines and rays,
            # tested on runs left out; its 32-lane prediction is modelled, not measured.
            held = lambda k: model.get(k) or {}
            at32 = {(p["volume"], p["distribution"]): p for p in model["predictions"] if p["subgroup_size"] == 32}
            predicted = [f"{v} {at32[(v, 'random')]['predicted_over_coherent']:.2f}" for v in dict.fromkeys(p["volume"] for p in model["predictions"]) if (v, "random") in at32 and at32[(v, "random")].get("predicted_over_coherent")]
            rows.append((
                f"Cost model of the sample stage ({model['points']} runs at {'/'.join(map(str, model['widths']))} lanes): largest relative error held out, by run / by width; predicted random / coherent at 32 lanes (modelled, thesis measured: bucky 1.62, jet 5.65, chameleon 1.52)",
                f"{100 * held('leave_one_out').get('max_relative_error', float('nan')):.1f}% / {100 * held('leave_one_width_out').get('max_relative_error', float('nan')):.1f}% (goal {100 * model['held_out_goal']:.0f}%; R² held out {held('leave_one_out').get('r2', float('nan')):.3f}); {', '.join(predicted)}",
                link("subgroups")))
    bench = path("docs/bench/frameless/output.md")
    if os.path.exists(bench):
        # The table of `cargo bench --bench frameless` that sets the sampler's cost per step
        # against the ray caster's (markdown: its output is not JSON).
        lines = open(bench).read().split("| data set | sample, ns per step |", 1)
        if len(lines) == 2:
            cells = []
            for line in lines[1].splitlines()[2:]:
                if not line.startswith("|"):
                    break
                c = [x.strip() for x in line.strip("|").split("|")]
                cells.append(f"{c[0]} {float(c[3]):.2f}x by the means, {float(c[4]):.2f}x by the minima")
            rows.append(("The coherent sampler's GPU time per ray-marching step over the framed ray caster's, one sample a pixel, the default camera, the two taking turns (goal: within 1.15x)", ", ".join(cells), link("bench-frameless")))
    filters = experiments("docs/thesis/filters")
    if filters:
        by = {c["configuration"]: c for c in filters["filters"]}
        age = [by[k]["stage_ms"]["reconstruct"]["min"] / by[k.replace("rotating", "static")]["stage_ms"]["reconstruct"]["min"] for k in by if " age rotating" in k]
        if age:
            rows.append(("The age filter's time rotating / static, by the minima, 3 data sets (thesis goal: within 10%)", f"{min(age):.2f}-{max(age):.2f}", link("thesis-filters")))
    peer = path("docs/peer/vtk/results.json")
    if os.path.exists(peer):
        by_mapper = {}
        for r in json.load(open(peer)).get("rows", []):
            by_mapper.setdefault(r["mapper"], []).append(r)
        for mapper, cases in by_mapper.items():
            shown = "; ".join(f"{r['case']}: {r.get('ratio', r['vtk_ms'] / r['frameless_ms']):.2f}x ({r['frameless_ms']:.0f} against {r['vtk_ms']:.0f} ms)" for r in cases)
            rows.append((f"Framed ray casting against VTK's {mapper} on the same machine (same volume, transfer function, camera, sample distance): how many times as fast, ms per frame (median)", shown, link("peer-vtk")))
        interactive = {}
        for r in json.load(open(peer)).get("interactive_rows", []):
            interactive.setdefault(r["case"], {}).setdefault(r["mapper"], []).append(r)
        cells, framed_cells = [], []
        short = {"vtkFixedPointVolumeRayCastMapper": "fixed-point", "vtkOpenGLGPUVolumeRayCastMapper": "GPU"}
        for case, mappers in interactive.items():
            parts, framed_parts = [], []
            for mapper, group in mappers.items():
                vtk = next((r for r in group if r["renderer"].startswith("VTK")), None)
                # Only our runs that held VTK's frame time compare at equal time.
                held = [r for r in group if not r["renderer"].startswith("VTK") and r.get("budget_held") is not False]
                best = lambda rows: max(rows, key=lambda r: r["psnr_db"], default=None)
                ours, framed = best([r for r in held if not r.get("framed")]), best([r for r in held if r.get("framed")])
                if vtk and ours:
                    parts.append(f"{short.get(mapper, mapper)} {ours['psnr_db'] - vtk['psnr_db']:+.1f} dB ({ours['psnr_db']:.1f} against {vtk['psnr_db']:.1f} at {vtk['ms_per_image']:.0f} ms)")
                if vtk and framed and framed["psnr_db"] >= 99.99:
                    # `frameless compare` caps identical images at 100 dB.
                    framed_parts.append(f"{short.get(mapper, mapper)}: our full-quality frame itself, {framed['ms_per_image']:.0f} against {vtk['ms_per_image']:.0f} ms")
                elif vtk and framed:
                    framed_parts.append(f"{short.get(mapper, mapper)} {framed['psnr_db'] - vtk['psnr_db']:+.1f} dB ({framed['psnr_db']:.1f}, {framed['renderer'].split(', ')[1]})")
            name = case.replace(' 256^3 uint8', '').replace(' 243x243x256 uint16', '').replace(' 181x217x181 uint8', '')
            if parts:
                cells.append(f"{name}: " + ", ".join(parts))
            if framed_parts:
                framed_cells.append(f"{name}: " + ", ".join(framed_parts))
        if cells:
            rows.append(("VTK's interactive mode against our frameless images at its frame time, the camera turning 2° an image: our best PSNR (of the runs that held its time) minus VTK's, each to its own full-quality image (goal: +3 dB)", "; ".join(cells), link("peer-vtk")))
        if framed_cells:
            rows.append(("The same against our framed ray caster at that time, its image made smaller and upscaled (`render --image-sample-distance`): the best that held the time, minus VTK's", "; ".join(framed_cells), link("peer-vtk")))
    equal_error = path("docs/equal-error/results.json")
    if os.path.exists(equal_error):
        by_mapper = {}
        for e in json.load(open(equal_error)).get("equal_error_rows", []):
            by_mapper.setdefault(e["peer"], []).append(e)
        for mapper, cases in by_mapper.items():
            goal = cases[0].get("goal")
            # "peer's blobs 256^3 uint8, 512x512, fixed" -> "peer's blobs, 512x512"
            name = lambda e: re.sub(r" \d+(\^3|x\d+x\d+) \w+", "", e["volume"].rsplit(", ", 1)[0])
            shown = "; ".join(f"{name(e)}: " + (f"{e['speedup']:.2f}x ({e['speedup_min']:.2f}x by our minima; step {e['step']:.3g} {e['classification']}{', adaptive' if e['adaptive'] else ''}, {e['ours_psnr_db']:.1f} against {e['peer_psnr_db']:.1f} dB)" if e["speedup"] is not None else f"not reached (best {e['ours_psnr_db']:.1f} against {e['peer_psnr_db']:.1f} dB)") for e in cases)
            rows.append((f"Framed ray casting against VTK's {mapper} at equal error (each against its own converged image): how many times as fast{f' (goal: {goal:g}x)' if goal else ''}", shown, link("equal-error")))
    equal = experiments("docs/equal-time")
    classification = experiments("docs/classification")
    if classification and "classification" in classification:
        c = classification["classification"]
        cells = [f"{v['volume']}, {v['tf']}: {v['pre2_vs_post1_db']:+.1f} dB at {v['pre2_over_post1_time']:.2f}x the time ({v['pre2_over_post1_time_min']:.2f}x by the minima){'' if v['met'] else ', not met'}" for v in c["summary"]]
        rows.append(("Pre-integrated classification at step 2 against post-classified at step 1, framed (goal: at least as accurate at no more than 0.6x the time)", "; ".join(cells), link("classification")))
        adaptive = [v for v in c.get("adaptive", []) if v["classification"] == "post" and v["step"] == 0.5 and v["tf"] == "bone"]
        if adaptive:
            cells = [f"{v['volume']}: {v['db_change']:+.1f} dB at {v['time_ratio']:.2f}x the time ({v['time_ratio_min']:.2f}x by the minima)" for v in adaptive]
            rows.append((f"Adaptive steps (`--adaptive {adaptive[0]['adaptive']}`) against fixed ones, framed, post-classified at step 0.5 through bone", "; ".join(cells), link("classification")))
    defaults = experiments("docs/defaults")
    if defaults and "defaults" in defaults:
        verdicts = defaults["defaults"]["verdicts"]
        cells = []
        for v in verdicts:
            if v["setting"] == "bricks":
                cells.append(f"{v['volume']}: bricks {v['bricks_over_default']:.2f}x ({v['bricks_over_default_min']:.2f}x by the minima)")
            else:
                cells.append(f"{v['volume']}, {v['setting']}: auto ({v['auto']}) {v['auto_over_fastest_mean']:.2f}x the fastest ({v['fastest_mean']})")
        rows.append(("Each default against the fastest choice, framed: the table and the volume memory `auto` resolves to, and bricks against the defaults (goals: the default the measured best; bricks within 1.15x)", "; ".join(cells), link("defaults")))
    ceiling = experiments("docs/ceiling")
    if ceiling and "ceiling" in ceiling:
        cells = [f"{c['volume']}: {c['gpu_ns_per_step']:.1f} against {c['cpu_ns_per_step']:.1f} ns ({c['gpu_over_cpu']:.2f}x; {c['gpu_over_cpu_min']:.2f}x by the minima)" for c in ceiling["ceiling"]]
        rows.append(("The framed ray caster's ns a sample on lavapipe against the same march as a plain Rust CPU kernel (eight rays in lock step, AVX2, both cores; below 1x: lavapipe's code is the faster)", "; ".join(cells), link("ceiling")))
    if equal and "equal_time_summary" in equal:
        scenes = {}
        # The whole framed frame's time beside each ratio: on a slow machine few framed frames fit
        # the scored second, and the ratio says as much about that as about frameless rendering
        # (not the smaller framed images' or VTK's policy's, which have rows of their own).
        # A scene is a data set and its view (records before the default view ran: close-ups).
        scene_of = lambda r: f"{r['volume']}, {r.get('view', 'close-up')}"
        framed = {(scene_of(r), r["motion"]): r["ms_per_image"] for r in equal.get("equal_time", {}).get("rows", []) if r["method"] == "framed" and r.get("image_sample_distance") in (None, 1.0) and r.get("policy") is None}
        strongest = {}
        stopped = {}
        autos = {}
        # The table auto read: this device's (written by an equal_time run, of these scenes
        # where its source names them) or the built-in one.
        source = (equal.get("equal_time", {}).get("calibration") or {}).get("source", "")
        table = "this device's, written by an equal_time run of the same scenes" if source.startswith("frameless bench") else "the built-in one"

        # A row a data set, its cells by view and camera path.
        name = lambda r: (f"{r['view']}, " if "view" in r else "") + r["motion"]
        for r in equal["equal_time_summary"]:
            # Records before the strongest baselines name the ratio against the full frame
            # `time_ratio`.
            ratio = r.get("time_ratio_vs_full_framed", r.get("time_ratio"))
            frame = framed.get((scene_of(r), r["motion"]))
            at = f" (framed frame {frame:.0f} ms)" if frame is not None else ""
            scenes.setdefault(r["volume"], []).append(f"{name(r)} {ratio:.1f}x{at}" if ratio is not None else f"{name(r)} not reached{at}")
            if "best_framed" in r:
                best = r["time_ratio_vs_best_framed"]
                gain = r["gain_db_vs_best_framed"]
                cell = f"{name(r)}: {best:.2f}x" if best is not None else f"{name(r)}: not reached"
                cell += f" against {r['best_framed']}" + (f", {gain:+.1f} dB at equal time" if gain is not None else ", no framed method at a frameless method's time")
                # Why (records since the stopping paths): a frameless sample's cost against a
                # framed ray's, and the share of the image that changes a display frame.
                why = []
                if r.get("sample_to_ray_cost") is not None:
                    why.append(f"a sample {r['sample_to_ray_cost']:.1f}x a ray")
                if r.get("changed_share") is not None:
                    why.append(f"{100 * r['changed_share']:.0f}% of pixels change a frame")
                if why:
                    cell += " (" + ", ".join(why) + ")"
                strongest.setdefault(r["volume"], []).append(cell)
            auto_of = r.get("auto")
            if auto_of and auto_of.get("vs_best_single_db") is not None:
                cell = f"{name(r)}: {auto_of['vs_best_single_db']:+.1f} dB against the best single method ({auto_of['best_single']}), {auto_of['vs_best_framed_db']:+.1f} dB against the best framed"
                if r.get("after_stop") is not None:
                    still = (r["after_stop"].get("framed_still_render_exact") or {}).get("ms")
                    exact = auto_of.get("after_stop_exact_ms")
                    cell += ", exact " + (f"{exact:.0f} ms" if exact is not None else "not") + " after the stop" + (f" (framed's still render {still:.0f} ms)" if still is not None else "")
                autos.setdefault(r["volume"], []).append(cell)
            stop = r.get("after_stop")
            if stop:
                said = lambda found: f"after {found['ms']:.0f} ms" if found else "not by the end"
                settled = stop["frameless_settled"]
                stopped.setdefault(r["volume"], []).append(f"{name(r)}: framed's still render exact {said(stop['framed_still_render_exact'])}, frameless settled (40 dB) {said(settled)}" + (f" ({settled['label']})" if settled else "") + f" and exact {said(stop['frameless_exact'])}")
        for volume, cells in scenes.items():
            rows.append((f"Equal GPU time, {volume}, 60 Hz display: how much less GPU time per image frameless rendering needs for the whole framed frame's error (goal: 4x rotating)", ", ".join(cells), link("equal-time")))
        for volume, cells in strongest.items():
            rows.append((f"The same against the strongest framed method (smaller images upscaled, VTK's policy), {volume}: the time ratio, and frameless's lead at equal time", "; ".join(cells), link("equal-time")))
        for volume, cells in stopped.items():
            rows.append((f"After the camera stops, {volume}: framed methods make the whole frame once (VTK's still render), frameless refines on; time from the stop", "; ".join(cells), link("equal-time")))
        for volume, cells in autos.items():
            rows.append((f"The auto strategy (per image the method its calibration table names for the camera's move on screen; table: {table}), {volume}: its PSNR at the display minus the best single method's and the best framed method's (goals: within 0.5 dB; +1 dB over framed in three scenes; exact after a stop no later than framed's still render)", "; ".join(cells), link("equal-time")))
    budget = experiments("docs/budget")
    if budget and "budget" in budget:
        cells = []
        for volume in dict.fromkeys(r["volume"] for r in budget["budget"]):
            rows_of = [r for r in budget["budget"] if r["volume"] == volume]
            ratios = [r["mean_over_budget"] for r in rows_of]
            held = [r["share_within_tolerance"] for r in rows_of]
            cells.append(f"{volume}: mean {min(ratios):.3f}-{max(ratios):.3f} of the budget, {100 * min(held):.0f}-{100 * max(held):.0f}% of iterations within 10%")
        first = budget["budget"][0]
        rows.append((f"The time budget held (`--budget-ms`), static and rotating 2°/iteration, budgets of half and twice the default iteration's time, after {first['settle_iterations']} iterations (goal: within 10%)", "; ".join(cells), link("budget")))
    motion = experiments("docs/motion")
    if motion and "motion" in motion:
        by = {(r["volume"], r["motion"], r["ratio"], r["variant"]): r for r in motion["motion"]}
        for volume in dict.fromkeys(r["volume"] for r in motion["motion"]):
            cells = []
            for name, key in [("jump", "fringe_psnr_db"), ("rotation", "psnr_db")]:
                m = next((r["motion"] for r in motion["motion"] if r["volume"] == volume and r["motion"].startswith({"jump": "jumping", "rotation": "rotating"}[name])), None)
                thesis = by.get((volume, m, 0.25, "thesis"))
                what = "fringe PSNR after the jump" if name == "jump" else "PSNR rotating 2°/iteration"
                parts = []
                variants = ["reprojection", "predictive", "both"] + (["reprojection_every_2", "reprojection_every_3"] if name == "rotation" else [])
                for variant in variants:
                    other = by.get((volume, m, 0.25, variant))
                    if thesis and other and thesis[key] is not None and other[key] is not None:
                        label = variant.replace("reprojection_every_", "reprojection every ")
                        parts.append(f"{label} {other[key] - thesis[key]:+.1f} dB at {other['ms_per_iteration'] / thesis['ms_per_iteration']:.2f}x the time")
                if parts:
                    cells.append(f"{what}: " + ", ".join(parts))
            jump = next((r["motion"] for r in motion["motion"] if r["volume"] == volume and r["motion"].startswith("jumping")), None)
            adapted = [(variant, by.get((volume, jump, 0.25, variant), {}).get("adapt_iterations")) for variant in ["thesis", "reprojection", "predictive", "both"]]
            if all(n is not None for _, n in adapted):
                cells.append("the tree adapted after the jump in " + ", ".join(f"{n} ({variant})" for variant, n in adapted) + " iterations")
            if cells:
                rows.append((f"Motion, {volume} filling the view, ratio 0.25: against the thesis' loop, GPU time per iteration beside (goals: +6 dB at the fringe after a jump; +3 dB rotating at most 1.10x the time; the tree adapted after the jump in at most half the thesis' iterations)", "; ".join(cells), link("motion")))
    adaptation = experiments("docs/adaptation")
    if adaptation and "adaptation" in adaptation:
        cells = []
        for volume in dict.fromkeys(r["volume"] for r in adaptation["adaptation"]):
            rows_of = [r for r in adaptation["adaptation"] if r["volume"] == volume and r["shift"] == "sudden"]
            default = next((r for r in rows_of if r["configuration"].startswith("weighted_hit (min area")), None)
            small = next((r for r in rows_of if r["configuration"].startswith("weighted_hit, min area")), None)
            small_predicted = next((r for r in rows_of if r["configuration"].startswith("weighted_hit, min area") and r["configuration"].endswith("prediction")), None)
            more_ops = next((r for r in rows_of if r["configuration"].endswith(" ops") and not r["configuration"].startswith("weighted_hit (")), None)
            n = lambda r: "not reached" if r is None or r["adapt_iterations"] is None else str(r["adapt_iterations"])
            if default and small and more_ops:
                cells.append(f"{volume} {n(default)} at the default smallest tile ({default['min_area']} px, {default['tile_area_before']:.0f} px over the volume: saturated), {n(small)} with {small['min_area']} px tiles" + (f" ({n(small_predicted)} with reprojection and prediction)" if small_predicted else "") + f", {n(more_ops)} with {more_ops['ops_per_iteration']} operations an iteration")
        if cells:
            rows.append(("Tree adaptation after a sudden shift (Table 5.8): iterations until the tiling's error is within 10% of converged", "; ".join(cells), link("adaptation")))
    framed, frameless = path("docs/stream/chameleon-render/output.md"), path("docs/stream/chameleon-run/summary.json")
    if os.path.exists(framed) and os.path.exists(frameless):
        f, r = json.load(open(framed)), json.load(open(frameless))
        s = f["stream"]
        state = "complete" if s["missing"] == 0 else f"{s['missing']} bricks still missing"
        run = f"frameless: every brick its samples needed in after {r['stream_complete_iteration'] + 1} iterations ({r['stream_complete_gpu_ms'] / 1e3:.1f} s GPU)" if r.get("stream_complete_iteration") is not None else "frameless: bricks still missing after the run"
        rows.append((f"Out of core: the full-size chameleon ({'x'.join(map(str, f['dims']))} {f['voxel_type']}) on a 2 GiB device heap, {f['width']}x{f['height']}, bricks streamed", f"framed: first image {s['first_ms']:.0f} ms GPU, {state} after {s['passes']} passes ({s['total_ms'] / 1e3:.1f} s GPU, {s['uploaded']} bricks, at most {s['upload_bricks']} a pass); {run}", link("stream-render")))
    # The MPI runs: each rank count's exactness, and the prediction held to the measured time.
    mpi_runs = [
        ("sort-last", lambda r, e: f"at most {e['max_levels_apart']:.0f} level{'s' if e['max_levels_apart'] != 1 else ''} apart, largest part {e['largest_part_share']:.3f} of an equal share",
         lambda r: f"Sort-last over MPI: {r['volume']} split among ranks, each its own lavapipe device, against one device (goal: within 1 level; the prediction within 20% of the measured time)",
         lambda r: f"predicted over measured time ({r['check_volume']}, one thread a device)"),
        ("sort-first", lambda r, e: f"{e['max_levels_apart']:.0f} levels apart",
         lambda r: f"Sort-first over MPI: {r['volume']}, {r['width']}x{r['height']}, the tree's leaves shared among ranks, each its own lavapipe device, rank 0 gathering the samples, against one device (goal: the same image for the same samples; the prediction within 20% of the measured time)",
         lambda r: f"after {r['iterations']} iterations, camera {r['motion']}; predicted over measured iteration time (one thread a device)"),
    ]
    for folder, exactness, title, checked in mpi_runs:
        results = path(f"docs/{folder}/results.json")
        if os.path.exists(results):
            r = json.load(open(results))
            exact = "; ".join(f"{e['ranks']} ranks: {exactness(r, e)}" for e in r["exactness"])
            check = ", ".join(f"{c['ranks']} ranks {c['predicted_over_measured']:.2f}" for c in r["check"])
            separator = " " if folder == "sort-first" else "; "
            rows.append((title(r), f"{exact}{separator}{checked(r)}: {check}", link(folder)))
    soak = path("docs/soak/output.md")
    if os.path.exists(soak):
        r = json.load(open(soak))
        rows.append((f"Soak: the frameless loop under a rotating camera, {r['width']}x{r['height']}, the tree checked on the device every {r['check_every']} iterations, the counter wrapping (goal: 10^6 iterations, memory flat within 1%)", f"{r['iterations']:,} iterations, {r['checks'] - r['checks_failed']} of {r['checks']} checks passed, host memory {r['rss_growth_percent']:+.2f}% after the warm-up, device memory {r['device_mb_start']:.2f} -> {r['device_mb_end']:.2f} MB, {r['health']['nan_pixels']} NaN pixels, " + (f"{r['validation_messages']} validation messages" if r.get('validation') else "without the validation layer (its own bookkeeping grows)"), link("soak")))
    return rows


def main():
    parts = ["# Results\n\nGenerated by `scripts/results.py` from the recorded runs; every section names the command, commit and device that made it (`scripts/record`). Absolute times on lavapipe drift from run to run: compare rows measured in one run.\n"]
    parts.append("\n".join(f"- [{title}](#{anchor})" for anchor, title, _, _ in SECTIONS) + "\n")
    for s in SECTIONS:
        parts.append(section(*s))
    open(path(DOCS, "results.md"), "w").write("\n\n".join(p.rstrip("\n") for p in parts) + "\n")
    # The recorded tables scaling.md shows between its markers.
    scaling_doc = path(DOCS, "scaling.md")
    for marker, folder in [("scaling", "docs/scaling"), ("sort-last", "docs/sort-last"), ("sort-first", "docs/sort-first")]:
        run = run_txt(folder)
        if not os.path.exists(scaling_doc) or run is None:
            continue
        doc = open(scaling_doc).read()
        head, tail = f"<!-- {marker} -->", f"<!-- end of {marker} -->"
        if head not in doc:
            continue
        if os.path.exists(path(folder, "report.md")):
            body = report_sections(open(path(folder, "report.md")).read(), folder)
            body = re.sub(r"^#+ .*\n", "", body, count=1, flags=re.M)
        elif os.path.exists(path(folder, "output.md")):
            body = re.sub(r"^#+ .*\n", "", output_body(open(path(folder, "output.md")).read()), count=1, flags=re.M)
        else:
            continue
        i = doc.index(head) + len(head)
        j = doc.index(tail, i)
        text = "\n" + provenance(folder, run) + "\n\n" + body.strip() + "\n"
        # Links relative to docs/, where scaling.md lies too.
        open(scaling_doc, "w").write(doc[:i] + text + doc[j:])
    readme = open(path("README.md")).read()
    head, tail = "<!-- headline -->", "<!-- end of headline -->"
    if head in readme:
        rows = headline()
        table = "\n| result | measured | recorded at | full table |\n|---|---|---|---|\n" + "".join(f"| {a} | {b} | {recorded(c)} | {c} |\n" for a, b, c in rows)
        i = readme.index(head) + len(head)
        j = readme.index(tail, i)
        open(path("README.md"), "w").write(readme[:i] + table + readme[j:])


if __name__ == "__main__":
    if len(sys.argv) > 1:
        sys.exit(__doc__)
    main()

import json, glob, statistics as st, sys
metrics = [
  ("lod", "LOD selection 4097², ranges, median µs", lambda j: j["select_us"]["median"], "lower"),
  ("sse", "LOD selection 4097², SSE, median µs", lambda j: j["select_us"]["median"], "lower"),
  ("pick", "picking 1025², rays/s (1 thread)", lambda j: j["rays_per_s"], "higher"),
  ("pick", "picker build 1025², ms", lambda j: j["build_ms"], "lower"),
  ("pick", "picker refit after a brush, ms", lambda j: j["refit_ms"], "lower"),
  ("edit", "brush edit 4097² r=20 m, median µs", lambda j: j["edit_us"]["median"], "lower"),
  ("render", "render CPU frame 1025² 640×360, median µs", lambda j: j["cpu_frame_us"]["median"], "lower"),
]
d = sys.argv[1] if len(sys.argv) > 1 else "/work/ab/out"
for key, name, f, better in metrics:
    rounds = sorted({int(p.split("-")[-1].split(".")[0]) for p in glob.glob(f"{d}/{key}-base-*.json")})
    b, h, ratio = [], [], []
    for r in rounds:
        try:
            vb = f(json.load(open(f"{d}/{key}-base-{r}.json"))); vh = f(json.load(open(f"{d}/{key}-head-{r}.json")))
        except Exception as e:
            continue
        b.append(vb); h.append(vh); ratio.append(vh / vb)
    if not b: continue
    # Best of the rounds (least disturbed by the host: the fastest run of each binary).
    best = (max(h) / max(b)) if better == "higher" else (min(h) / min(b))
    print(f"| {name} | {st.median(b):.4g} ({min(b):.4g}–{max(b):.4g}) | {st.median(h):.4g} ({min(h):.4g}–{max(h):.4g}) | {st.median(ratio):.3f} ({min(ratio):.3f}–{max(ratio):.3f}) | {best:.3f} | {len(b)} |")

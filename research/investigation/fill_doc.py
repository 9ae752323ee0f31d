"""Fill TABLE2/TABLE3/TABLE4 placeholders of docs/calibration.md from the data (re-runnable)."""
import glob, json, math, re, subprocess, sys
import pandas as pd
sys.path.insert(0, ".")
subprocess.run([sys.executable, "summarize.py"], capture_output=True)
s = pd.read_csv("data/summary.csv")
soft = lambda n: (n.startswith("scan_") or "kleg10" in n or "kleg7" in n or "kleg8" in n or "kleg12" in n or "kleg15" in n or "kleg20" in n)
def fmt(v, nd=3):
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.{nd}f}"
    return "" if v is None or v != v else str(v)
cols = ["fixed_points", "drift@0.6", "drift@2.4", "drift@2.7", "drift@3.1", "drift@3.4",
        "lpe_fore-hind@2.5", "hipz_fore-hind_mm@2.5", "twist_abs@2.5", "stance_in_contact", "duty_contact"]
hdr = ["setting", "walked 32 s?", "fixed points (slope)", "drift 0.6", "drift 2.4", "drift 2.7", "drift 3.1", "drift 3.4",
       "lpe f−h @2.5", "hip f−h @2.5 (mm)", "twist @2.5", "stance in contact", "duty"]
t2 = ["| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
for _, r in s.iterrows():
    if soft(r["name"]) or r["name"].startswith(("scan_", "roll_", "ramp_")):
        continue
    st = "yes" if r.status == "ok" else "**fell** (" + str(r.t_end_reason)[:4] + ")"
    if r.status != "ok":
        d = json.load(open(f"data/rmap_{r['name']}.json")); st = "**fell** at t = " + d["reason"].split("at t=")[-1][:5] + " s"
    t2.append("| " + " | ".join([r["name"], st] + [fmt(r.get(c), 2 if "mm" in c else 3) for c in cols]) + " |")
subprocess.run([sys.executable, "fine_map.py"] + [r for r in s["name"] if soft(r)], capture_output=True)
fm = pd.read_csv("data/fine_map.csv")
t3 = ["| setting | status | fixed points in 1.9–3.7 (S stable / U unstable, slope) | binned drift Δ13: drift per stride |", "|---|---|---|---|"]
for _, r in fm.iterrows():
    st = "ok" if r.status == "ok" else f"fell at t = {r.t_end} s"
    t3.append(f"| {r['name']} | {st} | {fmt(r['fixed_points(1.9-3.7)'])} | {fmt(r['binned drift (Δ13: drift)'])} |")
t4 = ["| setting | f | stand: twist 1/e time (ms) | diagonal support: twist at 50 ms (rad) | at 100 ms | lateral support: touchdown after (ms) |", "|---|---|---|---|---|---|"]
for p in sorted(glob.glob("data/roll_*.json")):
    d = json.load(open(p))
    for f in (2.0, 2.6, 3.2):
        st, dg, la = d.get(f"stand_f{f}"), d.get(f"diag_f{f}"), d.get(f"lat_f{f}")
        if not st: continue
        lt = la["touch"].get("2", [float("nan")])[0] * 1000 if la and la["touch"] else float("nan")
        t4.append(f"| {d['name']} | {f} | {1000*st['t_1e_s']:.0f} | {dg['theta_w_50ms']:.4f} | {dg['theta_w_100ms']:.4f} | {lt:.0f} |")
doc = open("../docs/calibration.md").read()
for key, tab in (("TABLE2", t2), ("TABLE3", t3), ("TABLE4", t4)):
    block = f"<!-- {key} -->\n" + "\n".join(tab) + f"\n<!-- /{key} -->"
    if f"<!-- {key} -->" in doc:
        doc = re.sub(f"<!-- {key} -->.*?<!-- /{key} -->", lambda m: block, doc, flags=re.S)
    else:
        doc = doc.replace(f"\n{key}\n", "\n" + block + "\n")
open("../docs/calibration.md", "w").write(doc)
print(len(t2), len(t3), len(t4))

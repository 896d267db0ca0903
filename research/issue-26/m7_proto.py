"""Prototype (measurement only, NOT sound in float32 as written: its margins are guesses):
interval bounds over blocks of B stored rows in the big moving groups, deferred until the
phase-1 kappa is known. Writes the patched C and counts it on the Cortex-M7 like m7_count.py.

Usage: python m7_proto.py OUTDIR B GROUPS(comma list)
"""
import os, sys, re
from pathlib import Path
import numpy as np
os.environ["REFGOV_CACHE_DIR"] = "/tmp/m7cache"
from refgov.export import generate_c
from refgov.export import c_source as cs
from refgov.export.c_source import _loads, _norm, _dot, _literal
from refgov.export.verify import build_cortex_m7, build_plugin, run_cortex_m7
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters

out = Path(sys.argv[1]); B = int(sys.argv[2]); chosen = [int(g) for g in sys.argv[3].split(",")]
design = design_envelope(QuadrotorParameters(), "minimal", cache=Path("/tmp/m7cache"))
ex = generate_c(design, "float32")
lit = lambda v: _literal(float(v), "float32")
f32 = np.float32
src = ex.source
tables, funcs, p1, defer = [], [], {}, []
for k in chosen:
    g = ex.groups[k]; cols = list(g.columns); w = len(cols)
    Hg = ex.H[g.start:g.stop][:, cols].astype(np.float32).astype(float)
    nb = (g.rows + B - 1) // B
    hi, lo, tc, ts = [], [], [], []
    for b in range(nb):
        rows = slice(b * B, min((b + 1) * B, g.rows))
        hi += list(np.nextafter(Hg[rows].max(0).astype(f32), f32(np.inf)))
        lo += list(np.nextafter(Hg[rows].min(0).astype(f32), f32(-np.inf)))
        tc.append(f32(ex.h_check[g.start:g.stop][rows].min() - 1e-5))
        ts.append(f32(ex.h_search[g.start:g.stop][rows].min() - 1e-5))
    arr = lambda name, vals: f"static const refgov_real {name}[{len(vals)}] = {{ {', '.join(lit(v) for v in vals)} }};\n"
    tables += [arr(f"refgov_bhi_{k}", hi), arr(f"refgov_blo_{k}", lo), arr(f"refgov_btc_{k}", tc), arr(f"refgov_bts_{k}", ts)]
    z = [f"z{q}" for q in range(w)]
    ub = " + ".join(f"refgov_max(hi[{q}] * z{q}, lo[{q}] * z{q})" for q in range(w))
    lin = [f"l{q}" for q in g.linear]; quad = [f"q{q}" for q in g.quadratic]
    l_loads = " ".join(f"const refgov_real l{q} = B1[{cs._Settings.__dict__ and 0 or 0}];" for q in [])
    # reuse the generated scan's first lines (loads) by regex from the source
    m = re.search(rf"static int refgov_scan_{k}\(int p,[^{{]*\{{\n(.*?)\n    const refgov_real \*w", src, re.S)
    head = m.group(1)
    body = re.search(rf"static int refgov_scan_{k}\(int p,.*?(    for \(; p < {g.stop}.*?\n    \}}\n)", src, re.S).group(1)
    rows_body = body.replace(f"p < {g.stop} &&", "p < end &&")
    funcs.append(f"""
/* block prototype, group {k} */
static int refgov_scan_rows_{k}(int p, int end, const refgov_real *Z, const refgov_real *B1, const refgov_real *B2,
                          unsigned char *slack, int check, refgov_real *kappa, refgov_real bound)
{{
{head}
    const refgov_real *w = refgov_w + {g.offset} + (p - {g.start}) * {w};
    refgov_real k = *kappa;
    refgov_real reach = REFGOV_REACH_FACTOR * k * (r1 + k * r2);
    (void)B1; (void)B2;
{rows_body}    *kappa = k;
    return p;
}}
static int refgov_scan_block_{k}(const refgov_real *Z, const refgov_real *B1, const refgov_real *B2,
                           unsigned char *slack, unsigned char *deferred, refgov_real *ubs, refgov_real *kappa)
{{
{head}
    const refgov_real bound = REFGOV_F * r0 + REFGOV_SKIP_MARGIN;
    int b, p;
    (void)r1; (void)r2;
    for (b = 0; b < {nb} && !(refgov_t[{g.start} + b * {B}] > bound); ++b) {{
        const refgov_real *hi = refgov_bhi_{k} + b * {w}, *lo = refgov_blo_{k} + b * {w};
        const refgov_real ub = {ub};
        const int first = {g.start} + b * {B}, end = first + {B} < {g.stop} ? first + {B} : {g.stop};
        if (ub < refgov_btc_{k}[b]) {{
            const unsigned char code = refgov_slack_code(refgov_btc_{k}[b] - ub);
            for (p = first; p < end; ++p)
                slack[p] = code;
            ubs[b] = ub;
            deferred[b] = 1;
            continue;
        }}
        deferred[b] = 0;
        p = refgov_scan_rows_{k}(first, end, Z, B1, B2, slack, 1, kappa, bound);
        if (p < 0)
            return -1;
        if (p < end) {{ ++b; return p | (b << 16); }}
    }}
    return ({g.start} + b * {B} < {g.stop} ? {g.start} + b * {B} : {g.stop}) | (b << 16);
}}
static void refgov_scan_defer_{k}(const refgov_real *Z, const refgov_real *B1, const refgov_real *B2,
                             unsigned char *slack, const unsigned char *deferred, const refgov_real *ubs,
                             int blocks, refgov_real *kappa)
{{
{head}
    int b;
    (void)r0;
    for (b = 0; b < blocks; ++b) {{
        const refgov_real k = *kappa;
        const int first = {g.start} + b * {B}, end = first + {B} < {g.stop} ? first + {B} : {g.stop};
        if (!deferred[b] || ubs[b] + REFGOV_REACH_FACTOR * k * (r1 + k * r2) < refgov_bts_{k}[b])
            continue;
        (void)refgov_scan_rows_{k}(first, end, Z, B1, B2, slack, 0, kappa, 3.0e38f);
    }}
}}
""")
    g_nb = nb
    p1[k] = (g, nb)
# the tables go before the functions; the inf literal
src = src.replace("static refgov_real refgov_max(", "".join(tables) + "static refgov_real refgov_max(", 1)
src = src.replace(" inff ", " (1.0f / 0.0f) ").replace("inff", "3.0e38f")
src = src.replace("\n/* The point test: z in the box", "".join(funcs) + "\n/* The point test: z in the box", 1)
decl = "".join(f"    unsigned char deferred_{k}[{nb}]; refgov_real ubs_{k}[{nb}]; int blocks_{k} = 0;\n" for k, (g, nb) in p1.items())
src = src.replace("    int next[REFGOV_GROUPS], i, s,", decl + "    int next[REFGOV_GROUPS], i, s,", 1)
for k, (g, nb) in p1.items():
    old = f"    if ((next[{k}] = refgov_scan_{k}({g.start}, Z0, B1, B2, slack, 1, &k)) < 0)\n        return refgov_fallback(v_base, v, kappa);\n"
    assert old in src, k
    new = (f"    if ((next[{k}] = refgov_scan_block_{k}(Z0, B1, B2, slack, deferred_{k}, ubs_{k}, &k)) < 0)\n"
           f"        return refgov_fallback(v_base, v, kappa);\n"
           f"    blocks_{k} = next[{k}] >> 16; next[{k}] &= 0xffff;\n")
    src = src.replace(old, new, 1)
    defer.append(f"    refgov_scan_defer_{k}(Z0, B1, B2, slack, deferred_{k}, ubs_{k}, blocks_{k}, &k);\n")
src = src.replace("    /* 3. grow each group", "".join(defer) + "    /* 3. grow each group", 1)
src = src.replace("#include <math.h>\n", "#include <math.h>\n", 1)
import dataclasses
ex2 = dataclasses.replace(ex, source=src)
out.mkdir(parents=True, exist_ok=True); (out / "refgov_governor.c").write_text(src)
inputs = np.load("/tmp/m7cache/inputs.npy")
plugin = build_plugin(out / "plugin")
build = build_cortex_m7(ex2, out / "m7")
target, counts = run_cortex_m7(build, ex2, inputs, out / "m7", plugin=plugin)
print("same outputs as base:", np.load("/tmp/m7cache/target_base.npy").tobytes() == target.tobytes())
print("median", np.median(counts), "worst", counts.max(), "mean", counts.mean())
print("code", build.code_bytes, "stack", build.stack_bytes)

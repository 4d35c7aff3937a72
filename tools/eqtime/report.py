"""Static HTML report of an equal-time study (results.json -> index.html next to the PNGs).

Works from file:// with no server and no network: images are PNG files next to the page (relative
paths), the data is embedded as a JSON literal, plots are inline SVG made here, the JS is plain.
Per scene: a viewer comparing two images (split slider or flip), a zoomed crop of a chosen region
(click the image to move it), the false-colour error maps, a table of relMSE and speed-ups, and
log-log convergence plots (relMSE against measured wall time).

`?selftest=1` runs checks in the page after load (images decode, plots drawn, controls switch
images, no script errors) and sets document.title to "PASS ..." or "FAIL: ..." (read by
browser_test.py through Chromium's --dump-dom).
"""
import html
import json
import math
import os

PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#17becf", "#7f7f7f", "#bcbd22"]


def _ok_runs(m):
    return [r for r in m["runs"] if r.get("ok", True) and "rel_mse" in r]


def by_budget(m):
    """Per budget: seed-averaged wall time, relMSE, robust relMSE, region relMSE, spp."""
    out = {}
    for r in _ok_runs(m):
        out.setdefault(r["budget"], []).append(r)
    rows = []
    for b in sorted(out):
        rs = out[b]
        avg = lambda k: sum(r[k] for r in rs) / len(rs)  # noqa: E731
        reg = [r["region"]["rel_mse"] for r in rs if r.get("region")]
        rows.append({"budget": b, "wall": avg("wall"), "setup": avg("setup"),
                     "render_time": avg("render_time"), "rel_mse": avg("rel_mse"),
                     "rel_mse_robust": avg("rel_mse_robust"), "spp": avg("spp"),
                     "region": sum(reg) / len(reg) if reg else None,
                     "mean_ratio": [sum(r["mean_ratio"][c] or 0 for r in rs) / len(rs)
                                    for c in range(3)],
                     "seeds": len(rs)})
    return rows


def _decades(lo, hi):
    a, b = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
    if a == b:
        b = a + 1
    return a, b


def svg_plot(scene, key, title):
    """Log-log plot of `key` against wall time, one polyline per method, slope -1 guide."""
    series = []
    for i, m in enumerate(scene["methods"]):
        pts = [(r["wall"], r[key]) for r in by_budget(m) if r.get(key) and r[key] > 0]
        if pts:
            series.append((m["label"], PALETTE[i % len(PALETTE)], pts))
    W, H, L, R, T, B = 460, 300, 62, 150, 24, 40
    if not series:
        return '<svg class="plot" width="%d" height="%d"><text x="10" y="20">no data</text></svg>' % (W, H)
    xs = [p[0] for s in series for p in s[2]]
    ys = [p[1] for s in series for p in s[2]]
    x0, x1 = _decades(min(xs), max(xs))
    y0, y1 = _decades(min(ys), max(ys))
    pw, ph = W - L - R, H - T - B

    def px(x):
        return L + (math.log10(x) - x0) / (x1 - x0) * pw

    def py(y):
        return T + (y1 - math.log10(y)) / (y1 - y0) * ph

    o = ['<svg class="plot" xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" '
         'data-key="%s">' % (W, H, key),
         '<text x="%d" y="15" font-size="13" font-weight="bold">%s</text>' % (L, html.escape(title)),
         '<rect x="%d" y="%d" width="%d" height="%d" fill="none" stroke="#444"/>' % (L, T, pw, ph)]
    for e in range(x0, x1 + 1):
        for k in range(1, 10):
            v = k * 10.0 ** e
            if 10.0 ** x0 <= v <= 10.0 ** x1:
                x = px(v)
                o.append('<line x1="%.1f" y1="%d" x2="%.1f" y2="%d" stroke="%s"/>' % (
                    x, T, x, T + ph, "#bbb" if k == 1 else "#eee"))
        o.append('<text x="%.1f" y="%d" font-size="11" text-anchor="middle">%g</text>' % (
            px(10.0 ** e), T + ph + 14, 10.0 ** e))
    for e in range(y0, y1 + 1):
        y = py(10.0 ** e)
        o.append('<line x1="%d" y1="%.1f" x2="%d" y2="%.1f" stroke="#bbb"/>' % (L, y, L + pw, y))
        o.append('<text x="%d" y="%.1f" font-size="11" text-anchor="end">1e%d</text>' % (
            L - 4, y + 4, e))
    o.append('<text x="%d" y="%d" font-size="11" text-anchor="middle">wall time incl. setup '
             '(s)</text>' % (L + pw // 2, H - 6))
    # slope -1 guide through the first point of the first series
    gx, gy = series[0][2][0]
    gx2 = 10.0 ** x1
    gy2 = gy * gx / gx2
    o.append('<line x1="%.1f" y1="%.1f" x2="%.1f" y2="%.1f" stroke="#999" '
             'stroke-dasharray="4 3"/>' % (px(gx), py(gy), px(gx2), py(max(gy2, 10.0 ** y0))))
    for j, (label, col, pts) in enumerate(series):
        pts = sorted(pts)
        o.append('<polyline class="series" fill="none" stroke="%s" stroke-width="2" '
                 'points="%s"/>' % (col, " ".join("%.1f,%.1f" % (px(x), py(y)) for x, y in pts)))
        for x, y in pts:
            o.append('<circle cx="%.1f" cy="%.1f" r="3" fill="%s"><title>%s: %.3g at %.2f s'
                     '</title></circle>' % (px(x), py(y), col, html.escape(label), y, x))
        ly = T + 12 + 16 * j
        o.append('<line x1="%d" y1="%d" x2="%d" y2="%d" stroke="%s" stroke-width="2"/>' % (
            L + pw + 8, ly - 4, L + pw + 26, ly - 4, col))
        o.append('<text x="%d" y="%d" font-size="11">%s</text>' % (L + pw + 30, ly,
                                                                    html.escape(label)))
    o.append('<text x="%d" y="%d" font-size="10" fill="#777">dashed: slope -1</text>' % (
        L + pw + 8, T + ph))
    o.append("</svg>")
    return "\n".join(o)


def fmt(v, spec="%.3g"):
    return "-" if v is None else spec % v


def ratio_cell(ratio):
    """Mean ratios; flagged when a channel is more than 2 % off (a biased or partial estimate:
    its relMSE and speed-up are then not a fair efficiency measure)."""
    text = " / ".join("%.3f" % v for v in ratio)
    if any(abs(v - 1) > 0.02 for v in ratio):
        return '<span class="warn" title="mean differs from the reference by more than 2 %%">' \
               '%s &#9888;</span>' % text
    return text


def table(scene):
    base = scene["methods"][0] if scene["methods"] else None
    base_rows = {r["budget"]: r for r in by_budget(base)} if base else {}
    has_region = any(r.get("region") for m in scene["methods"] for r in by_budget(m))
    h = ['<table class="metrics"><thead><tr><th>method</th><th>budget s</th><th>wall s</th>'
         '<th>setup s</th><th>spp</th><th>relMSE</th><th>robust relMSE</th>',
         '<th>crop relMSE</th>' if has_region else '',
         '<th>speed-up vs %s</th><th>mean ratio R/G/B</th></tr></thead><tbody>' % (
             html.escape(base["label"]) if base else "-")]
    for m in scene["methods"]:
        for r in by_budget(m):
            b = base_rows.get(r["budget"])
            # At equal time, relMSE ~ 1/time for unbiased estimators, so the relMSE ratio is the
            # time a method saves to reach the same error.
            sp = b["rel_mse"] / r["rel_mse"] if b and r["rel_mse"] > 0 else None
            h.append('<tr data-method="%s"><td>%s</td><td>%g</td><td>%.2f</td><td>%.2f</td>'
                     '<td>%.0f</td><td>%s</td><td>%s</td>%s<td>%s</td><td>%s</td></tr>' % (
                         html.escape(m["id"]), html.escape(m["label"]), r["budget"], r["wall"],
                         r["setup"], r["spp"], fmt(r["rel_mse"], "%.4g"),
                         fmt(r["rel_mse_robust"], "%.4g"),
                         "<td>%s</td>" % fmt(r["region"], "%.4g") if has_region else "",
                         fmt(sp, "%.2f&times;"), ratio_cell(r["mean_ratio"])))
    h.append("</tbody></table>")
    return "".join(h)


CSS = """
body{font-family:system-ui,sans-serif;margin:16px;max-width:1400px;color:#222}
h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:40px}
.viewer{position:relative;display:inline-block;cursor:crosshair;line-height:0;border:1px solid #888}
.viewer img{display:block;image-rendering:pixelated}
.viewer .top{position:absolute;left:0;top:0}
.viewer .split{position:absolute;top:0;bottom:0;width:2px;background:#fff;box-shadow:0 0 2px #000}
.viewer .roi{position:absolute;border:2px solid #0f0;pointer-events:none}
.crop{display:inline-block;overflow:hidden;position:relative;border:1px solid #888;
      vertical-align:top;margin-left:12px}
.crop img{position:absolute;image-rendering:pixelated;transform-origin:0 0}
.controls{margin:8px 0}.controls label{margin-right:12px}
.errs{display:flex;flex-wrap:wrap;gap:8px}.errs figure{margin:0;font-size:12px}
.errs img{image-rendering:pixelated;border:1px solid #888}
table.metrics{border-collapse:collapse;font-size:13px;margin:8px 0}
table.metrics td,table.metrics th{border:1px solid #ccc;padding:2px 6px;text-align:right}
table.metrics td:first-child{text-align:left}
.bar{height:12px;width:300px;display:inline-block;vertical-align:middle;border:1px solid #888}
.note{font-size:12px;color:#555}.plots{display:flex;flex-wrap:wrap;gap:12px}
pre#selftest{background:#f4f4f4;padding:6px}pre#selftest:empty{display:none}.warn{color:#b00}
"""

JS = r"""
'use strict';
const $ = (q, el) => (el || document).querySelector(q);
const $$ = (q, el) => Array.from((el || document).querySelectorAll(q));
const errors = [];
window.addEventListener('error', e => errors.push('script error: ' + e.message + ' @' + e.lineno));
const origError = console.error;
console.error = function (...a) { errors.push('console.error: ' + a.join(' ')); origError.apply(console, a); };

function imagesOf(scene) {
  // Every selectable picture: the reference and each method's run at each budget (seed 0).
  const list = [{key: 'reference', label: 'reference', src: scene.reference.preview, err: null}];
  for (const m of scene.methods) for (const r of m.runs) {
    if (!r.preview || r.seed !== scene.seed0) continue;
    list.push({key: m.id + '@' + r.budget, method: m.id, budget: r.budget,
               label: m.label + ' ' + r.budget + ' s', src: r.preview, err: r.error_image});
  }
  return list;
}

function setupScene(sec, scene) {
  const list = imagesOf(scene);
  const find = k => list.find(x => x.key === k) || list[0];
  const selA = $('.selA', sec), selB = $('.selB', sec), zoom = $('.zoom', sec);
  for (const sel of [selA, selB]) for (const it of list) {
    const o = document.createElement('option'); o.value = it.key; o.textContent = it.label; sel.appendChild(o);
  }
  // Default A: the baseline (first method) at its largest budget.
  const first = list.filter(x => x.method === (scene.methods[0] || {}).id).pop();
  selA.value = first ? first.key : 'reference';
  selB.value = 'reference';
  const v = $('.viewer', sec), top = $('.top', v), bottom = $('.bottom', v), split = $('.split', v);
  const roi = $('.roi', v), crop = $('.crop', sec), cropA = $('.cropA', crop), slider = $('.slider', sec);
  const [W, H] = scene.res || [0, 0];
  const S = Number(v.dataset.scale || 1);  // display scale of the main viewer
  let r = scene.crop ? scene.crop.slice() : [Math.floor(W / 4), Math.floor(H / 4), Math.max(1, Math.floor(W / 4)), Math.max(1, Math.floor(H / 4))];
  let flipped = false;
  function render() {
    const a = find(selA.value), b = find(selB.value);
    const showA = $('.showerr', sec).checked && a.err ? a.err : a.src;
    top.src = flipped ? b.src : showA; bottom.src = flipped ? showA : b.src;
    const s = Number(slider.value);
    top.style.clipPath = 'inset(0 ' + (100 - s) + '% 0 0)';
    split.style.left = s + '%';
    const z = Number(zoom.value);
    roi.style.left = (r[0] * S) + 'px'; roi.style.top = (r[1] * S) + 'px';
    roi.style.width = (r[2] * S) + 'px'; roi.style.height = (r[3] * S) + 'px';
    crop.style.width = (r[2] * z) + 'px'; crop.style.height = (r[3] * z) + 'px';
    cropA.src = top.src;
    cropA.style.transform = 'translate(' + (-r[0] * z) + 'px,' + (-r[1] * z) + 'px) scale(' + z + ')';
    $('.cropB', crop).src = bottom.src;
    $('.cropB', crop).style.transform = cropA.style.transform;
    cropA.style.clipPath = top.style.clipPath;
    $('.caption', sec).textContent = (flipped ? 'showing ' + b.label + ' | ' + a.label : a.label + ' (left) | ' + b.label + ' (right)');
  }
  for (const el of [selA, selB, zoom, slider, $('.showerr', sec)]) el.addEventListener('input', render);
  $('.flip', sec).addEventListener('click', () => { flipped = !flipped; render(); });
  v.addEventListener('click', e => {
    const b = v.getBoundingClientRect();
    const x = Math.round((e.clientX - b.left) / S), y = Math.round((e.clientY - b.top) / S);
    r[0] = Math.max(0, Math.min(W - r[2], x - Math.floor(r[2] / 2)));
    r[1] = Math.max(0, Math.min(H - r[3], y - Math.floor(r[3] / 2)));
    render();
  });
  render();
  return {list, selA, selB, top, bottom, slider, flip: $('.flip', sec), render};
}

const ctl = [];
window.addEventListener('DOMContentLoaded', () => {
  for (const sc of DATA.scenes) {
    const sec = document.getElementById('scene-' + sc.id);
    if (sec && sc.methods.length) ctl.push(setupScene(sec, sc));
  }
});

function loaded(img) {
  return new Promise(res => {
    if (img.complete && img.naturalWidth > 0) return res(true);
    if (img.complete) return res(false);
    img.addEventListener('load', () => res(img.naturalWidth > 0), {once: true});
    img.addEventListener('error', () => res(false), {once: true});
  });
}

async function selftest() {
  const fails = [];
  const imgs = $$('img');
  const ok = await Promise.all(imgs.map(loaded));
  imgs.forEach((im, i) => { if (!ok[i]) fails.push('image did not load: ' + im.getAttribute('src')); });
  if (!imgs.length) fails.push('no images');
  const nScenes = DATA.scenes.filter(s => s.methods.length).length;
  if (!nScenes) fails.push('no scene with results');
  if (ctl.length !== nScenes) fails.push('controls set up for ' + ctl.length + ' of ' + nScenes + ' scenes');
  if ($$('svg.plot polyline.series').length < nScenes) fails.push('convergence plots missing');
  if ($$('table.metrics tbody tr').length < nScenes) fails.push('metric tables empty');
  for (const c of ctl) {
    // Switch image A to every entry: the top image must follow and decode.
    for (const it of c.list) {
      c.selA.value = it.key; c.selA.dispatchEvent(new Event('input'));
      if (!c.top.src.endsWith(it.src)) fails.push('select did not switch to ' + it.key);
      if (!(await loaded(c.top))) fails.push('switched image did not load: ' + it.src);
    }
    const before = c.top.src;
    c.flip.click();
    if (c.top.src === before && c.list.length > 1 && c.selA.value !== c.selB.value) fails.push('flip did not swap');
    c.flip.click();
    c.slider.value = '20'; c.slider.dispatchEvent(new Event('input'));
    if (!c.top.style.clipPath.includes('80%')) fails.push('slider did not move the split');
  }
  fails.push(...errors);
  const n = imgs.length;
  document.title = fails.length ? 'FAIL: ' + fails.join('; ') : 'PASS (' + n + ' images, ' + ctl.length + ' scenes)';
  $('#selftest').textContent = document.title;
}
if (new URLSearchParams(location.search).get('selftest') === '1') {
  window.addEventListener('load', () => { selftest().catch(e => { document.title = 'FAIL: ' + e; }); });
}
"""


def ramp_css():
    stops = [[0.0, 0.0, 0.02], [0.25, 0.04, 0.45], [0.72, 0.18, 0.40], [0.98, 0.55, 0.10],
             [0.99, 0.99, 0.75]]
    return "linear-gradient(to right,%s)" % ",".join(
        "rgb(%d,%d,%d)" % tuple(round(255 * c) for c in s) for s in stops)


def check_text(ref):
    """One sentence on the reference's independent check run (eqtime "check"), or ''."""
    c = ref.get("check")
    if not c:
        return ""
    z = c["ztest"]["ztest"]
    return ("Checked against %s: %.2f %% of per-pixel values and %.1f %% of 8x8 blocks pass the "
            "Z-test (Sidak, alpha 0.01), image means differ by %+.3f %% (%+.2f standard errors)"
            % (c["how"], 100 * z["pass_fraction"], 100 * z["block_pass_fraction"],
               100 * z["mean_rel_diff"], z["mean_z"]))


def scene_html(s):
    sid = html.escape(s["id"])
    out = ['<section id="scene-%s"><h2>%s</h2>' % (sid, html.escape(s["title"]))]
    params = ", ".join("%s=%s" % kv for kv in s["params"].items())
    chk = check_text(s["reference"])
    out.append('<p class="note">scene <code>%s</code> %s, %s px, max_depth %s. Reference: %s.%s</p>'
               % (html.escape(s["file"]), html.escape(params),
                  "x".join(str(v) for v in s["res"] or []), s.get("max_depth"),
                  html.escape(s["reference"].get("how", "?")),
                  (" " + html.escape(chk) + ".") if chk else ""))
    for sk in s["skipped"]:
        out.append('<p class="note">not run: %s (%s)</p>' % (html.escape(sk["label"]),
                                                             html.escape(sk["why"])))
    if not s["methods"]:
        out.append("<p>no results</p></section>")
        return "".join(out)
    w, h = (s["res"] or [256, 256])[:2]
    out.append('<div class="controls"><label>A <select class="selA"></select></label>'
               '<label>B <select class="selB"></select></label>'
               '<label><input type="checkbox" class="showerr"> A as error map</label>'
               '<button class="flip">flip A/B</button> '
               '<label>split <input type="range" class="slider" min="0" max="100" value="50">'
               '</label><label>crop zoom <select class="zoom"><option>2</option>'
               '<option selected>4</option><option>8</option></select></label>'
               ' <span class="note">click the image to move the crop</span></div>')
    ref = html.escape(s["reference"]["preview"])
    sc = 2 if max(w, h) <= 320 else 1  # small renders are shown at 2x (pixelated)
    out.append('<div><div class="viewer" data-scale="%d" style="width:%dpx;height:%dpx">'
               '<img class="bottom" width="%d" height="%d" src="%s" alt="B">'
               '<img class="top" width="%d" height="%d" src="%s" alt="A">'
               '<div class="split"></div><div class="roi"></div></div>'
               '<div class="crop"><img class="cropB" width="%d" height="%d" src="%s" alt="">'
               '<img class="cropA" width="%d" height="%d" src="%s" alt=""></div>'
               '<div class="caption note"></div></div>' % (
                   sc, w * sc, h * sc, w * sc, h * sc, ref, w * sc, h * sc, ref, w, h, ref,
                   w, h, ref))
    # error maps at the largest budget, seed 0
    out.append('<h3>False-colour error at the largest budget</h3><p class="note">per-pixel RMS '
               'relative error, log scale: 10<sup>-3</sup> <span class="bar" style="background:%s">'
               '</span> 10<sup>1</sup> (same scale for every method)</p><div class="errs">'
               % ramp_css())
    for m in s["methods"]:
        runs = [r for r in _ok_runs(m) if r["seed"] == s["seed0"]]
        if runs:
            r = max(runs, key=lambda r: r["budget"])
            out.append('<figure><img src="%s" width="%d" height="%d" alt="error %s"><figcaption>'
                       '%s, %g s: relMSE %.3g</figcaption></figure>' % (
                           html.escape(r["error_image"]), min(w, 320),
                           round(h * min(w, 320) / w), html.escape(m["id"]),
                           html.escape(m["label"]), r["budget"], r["rel_mse"]))
    out.append("</div><h3>Metrics</h3>")
    out.append(table(s))
    out.append('<div class="plots">%s%s%s</div>' % (
        svg_plot(s, "rel_mse", "relMSE vs time"),
        svg_plot(s, "rel_mse_robust", "robust relMSE vs time"),
        svg_plot(s, "region", "crop relMSE vs time") if s.get("crop") else ""))
    out.append('<details><summary>how each run was made</summary><ul class="note">')
    for m in s["methods"]:
        r = next(iter(_ok_runs(m)), None)
        if r:
            out.append("<li><b>%s</b>: <code>%s</code></li>" % (
                html.escape(m["label"]), html.escape(r.get("command", "?"))))
    out.append("</ul></details></section>")
    return "".join(out)


def write(res, odir):
    """Writes odir/index.html for results `res` (paths in it are relative to odir)."""
    for s in res["scenes"]:
        seeds = [r["seed"] for m in s["methods"] for r in _ok_runs(m)]
        s["seed0"] = min(seeds) if seeds else 0
    data = json.dumps(res).replace("</", "<\\/")
    body = "".join(scene_html(s) for s in res["scenes"])
    cfg = res["config"]
    page = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>bslc equal-time report: %s</title>
<style>%s</style></head><body>
<h1>Equal-time comparison: %s</h1>
<p class="note">created %s on %s CPUs (%s threads per renderer). Budgets %s s, seeds %s.
relMSE = mean over pixels and channels of (x - ref)<sup>2</sup> / (ref<sup>2</sup> + 0.01);
robust relMSE drops the worst 0.1 %% of pixels; speed-up = baseline relMSE / method relMSE at the same
budget (the time saved for equal error, if both converge as 1/t); &#9888; marks a mean more than
2 %% off the reference (biased, partial, or too few samples), where relMSE is not a fair efficiency
measure. Wall time includes preprocessing (scene load, BVH, JIT); setup is shown separately.</p>
<pre id="selftest"></pre>
%s
<script>const DATA = %s;</script>
<script>%s</script>
</body></html>
""" % (html.escape(res["name"]), CSS, html.escape(res["name"]), res.get("created", "?"),
       res["host"]["cpus"], res["host"]["threads"] or "all",
       ", ".join("%g" % b for b in cfg["budgets"]),
       ", ".join(str(v) for v in cfg.get("seeds", [0])), body, data, JS)
    # The convergence plots also as standalone SVG files, for docs (docs/figures/...).
    plots = [("%s_%s.svg" % (s["id"], key), svg_plot(s, key, title)) for s in res["scenes"]
             for key, title in (("rel_mse", "%s: relMSE vs time" % s["id"]),
                                ("rel_mse_robust", "%s: robust relMSE vs time" % s["id"]))]
    for name, text in [("index.html", page), ("summary.md", markdown(res))] + plots:
        tmp = os.path.join(odir, name + ".tmp")
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, os.path.join(odir, name))


def markdown(res):
    """A Markdown summary (per scene: method x budget table), written next to index.html as
    summary.md so docs/benchmarks.md can quote measured figures verbatim."""
    out = []
    for s in res["scenes"]:
        out.append("### %s\n" % s["title"])
        out.append("Reference: %s.\n" % s["reference"].get("how", "?"))
        if check_text(s["reference"]):
            out.append(check_text(s["reference"]) + ".\n")
        if s["skipped"]:
            out.append("Not run: %s.\n" % ", ".join(k["label"] for k in s["skipped"]))
        base = s["methods"][0] if s["methods"] else None
        base_rows = {r["budget"]: r for r in by_budget(base)} if base else {}
        out.append("| method | budget s | wall s | setup s | spp | relMSE | robust relMSE | "
                   "crop relMSE | speed-up vs %s | mean ratio R/G/B |" % (
                       base["label"] if base else "-"))
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for m in s["methods"]:
            for r in by_budget(m):
                b = base_rows.get(r["budget"])
                sp = b["rel_mse"] / r["rel_mse"] if b and r["rel_mse"] > 0 else None
                out.append("| %s | %g | %.2f | %.2f | %.0f | %.4g | %.4g | %s | %s | %s |" % (
                    m["label"], r["budget"], r["wall"], r["setup"], r["spp"], r["rel_mse"],
                    r["rel_mse_robust"], fmt(r["region"], "%.4g"), fmt(sp, "%.2f"),
                    " / ".join("%.3f" % v for v in r["mean_ratio"])))
        out.append("")
    return "\n".join(out)

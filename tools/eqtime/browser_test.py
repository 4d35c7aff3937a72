#!/usr/bin/env python3
"""Browser test of the equal-time report: builds a tiny report (the `smoke` preset: a 32x32
Cornell box, two bslc methods, sub-second budgets; a few seconds in all) and opens it in headless
Chromium from file:// with `?selftest=1`. The page's own self-test (report.py) checks that every
image decodes, plots and tables exist, the selects/flip/slider switch the images, and no script or
console error happened, then writes PASS/FAIL into document.title, read here from --dump-dom.
No network is used (Chromium's background networking is off; the page loads nothing remote).

Usage: browser_test.py [--bslc PATH] [--chromium PATH] [--keep DIR]
Exit code 0 on PASS, 1 on FAIL, 2 when Chromium or bslc is missing.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--allow-file-access-from-files", "--virtual-time-budget=15000"]


def find_bslc(arg):
    if arg:
        return arg
    tgt = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    for prof in ("release", "debug"):
        p = os.path.join(tgt, prof, "bslc")
        if os.path.exists(p):
            return p
    return None


def run_page(chromium, url, profile):
    cmd = [chromium] + FLAGS + ["--user-data-dir=" + profile, "--dump-dom", url]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    # the page title is the first <title> (the SVG plots have <title> tooltips further down)
    m = re.search(r"<title>(.*?)</title>", p.stdout, re.S)
    return (m.group(1).strip() if m else "FAIL: no title in the dumped DOM"), p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bslc")
    ap.add_argument("--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser"))
    ap.add_argument("--keep", help="build the report here and keep it")
    a = ap.parse_args()
    if not a.chromium:
        print("browser test: chromium not found", file=sys.stderr)
        return 2
    exe = find_bslc(a.bslc)
    if not exe:
        print("browser test: no bslc binary (cargo build -p bslc)", file=sys.stderr)
        return 2
    work = a.keep or tempfile.mkdtemp(prefix="bslc-eqtime-")
    profile = tempfile.mkdtemp(prefix="bslc-chromium-")
    try:
        r = subprocess.run([sys.executable, os.path.join(HERE, "eqtime.py"), "--preset", "smoke",
                            "--out", work, "--bslc", exe], capture_output=True, text=True)
        if r.returncode != 0:
            print(r.stderr, file=sys.stderr)
            print("browser test: FAIL (report generation)")
            return 1
        page = os.path.join(work, "smoke", "index.html")
        title, p = run_page(a.chromium, "file://" + page + "?selftest=1", profile)
        print("self-test:", title)
        # A control run: without ?selftest the page must not report anything (title untouched).
        profile2 = tempfile.mkdtemp(prefix="bslc-chromium-")
        plain, _ = run_page(a.chromium, "file://" + page, profile2)
        shutil.rmtree(profile2, ignore_errors=True)
        if not plain.startswith("bslc equal-time report"):
            print("browser test: FAIL (page title without self-test: %r)" % plain)
            return 1
        if title.startswith("PASS"):
            print("browser test: PASS")
            return 0
        print(p.stderr[-3000:], file=sys.stderr)
        print("browser test: FAIL")
        return 1
    finally:
        shutil.rmtree(profile, ignore_errors=True)
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())

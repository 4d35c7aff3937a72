//! Long-render behaviour of the binary: interrupts (SIGINT, SIGTERM, a second signal), checkpoints
//! and resume (also after `kill -9`), and the memory limit. Each test spawns `bslc`, signals it
//! with the `kill` command and checks exit codes, the written EXR (its pixels and `spp`
//! metadata), timing and messages.

mod common;

use common::{bslc, scratch};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn cbox() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/mitsuba3-cbox/cbox-rgb.xml")
}

/// The arguments of a render of `scene` to out.exr that would take far longer than any test
/// (100000 spp) and writes run.bslck every 0.05 s: it runs until the test signals it.
fn until_signalled<'a>(scene: &'a Path, res: &'a str, integrator: &'a str) -> Vec<&'a str> {
    let scene = scene.to_str().unwrap();
    vec![
        "render",
        scene,
        "--res",
        res,
        "--integrator",
        integrator,
        "--spp",
        "100000",
        "-o",
        "out.exr",
        "--checkpoint",
        "run.bslck",
        "--checkpoint-every",
        "0.05",
    ]
}

fn spawn(dir: &Path, args: &[&str]) -> Child {
    bslc()
        .current_dir(dir)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{sig} failed");
}

/// `next_pass` of a checkpoint file (None while it does not exist or is being replaced).
fn checkpoint_passes(path: &Path) -> Option<u32> {
    let b = std::fs::read(path).ok()?;
    let text = String::from_utf8_lossy(&b[..b.len().min(8192)]).into_owned();
    text.lines()
        .find_map(|l| l.strip_prefix("next_pass\t"))
        .and_then(|v| v.parse().ok())
}

/// Waits until the checkpoint holds at least `n` passes (the render is then surely running).
fn wait_for_passes(child: &mut Child, ckpt: &Path, n: u32) -> u32 {
    let t0 = Instant::now();
    loop {
        if let Some(p) = checkpoint_passes(ckpt).filter(|&p| p >= n) {
            return p;
        }
        if let Ok(Some(status)) = child.try_wait() {
            panic!("bslc ended ({status}) before its checkpoint had {n} passes");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint with {n} passes"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn wait(child: Child) -> (i32, String, Duration) {
    let t0 = Instant::now();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        t0.elapsed(),
    )
}

fn read_exr(path: &Path) -> (bslc_imageio::Image, Vec<(String, String)>) {
    bslc_imageio::read_exr_with_metadata(path).unwrap()
}

fn meta<'a>(m: &'a [(String, String)], key: &str) -> &'a str {
    m.iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("no '{key}' metadata in {m:?}"))
}

/// Every channel's samples, bit patterns, by name.
fn pixels(img: &bslc_imageio::Image) -> Vec<(String, Vec<u32>)> {
    let mut v: Vec<(String, Vec<u32>)> = img
        .channels
        .iter()
        .map(|c| (c.name.clone(), c.data.iter().map(|x| x.to_bits()).collect()))
        .collect();
    v.sort();
    v
}

/// SIGINT / SIGTERM: the pass in flight is abandoned within a second, the image of the completed
/// passes is written with their count in its metadata, and the exit code is 130 / 143.
#[test]
fn first_signal_writes_the_completed_passes() {
    for (sig, code) in [("INT", 130), ("TERM", 143)] {
        let dir = scratch(&format!("sig{sig}"));
        let scene = cbox();
        let mut child = spawn(&dir, &until_signalled(&scene, "48x48", "lvcbpt"));
        let seen = wait_for_passes(&mut child, &dir.join("run.bslck"), 2);
        signal(&child, sig);
        let (rc, stderr, took) = wait(child);
        assert_eq!(rc, code, "SIG{sig}: exit code; stderr:\n{stderr}");
        assert!(
            took < Duration::from_secs(1),
            "SIG{sig}: exit took {took:?} (stderr:\n{stderr})"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(stderr.contains(&format!("SIG{sig}")), "{stderr}");
        let (img, m) = read_exr(&dir.join("out.exr"));
        let spp: u32 = meta(&m, "spp").parse().unwrap();
        assert!(spp >= seen && spp < 100000, "spp {spp}, seen {seen}");
        assert_eq!(meta(&m, "interrupted"), format!("SIG{sig} after {spp} spp"));
        // The checkpoint written on the interrupt holds exactly the image's passes.
        assert_eq!(checkpoint_passes(&dir.join("run.bslck")), Some(spp));
        let rgb = img.to_rgb_interleaved().unwrap();
        assert!(rgb.iter().all(|v| v.is_finite()) && rgb.iter().any(|&v| v > 0.0));
    }
}

/// A second signal exits at once with the signal's code and leaves the output as it was (the
/// test hook holds the process between the render and the write).
#[test]
fn second_signal_quits_without_writing() {
    let dir = scratch("second");
    std::fs::write(dir.join("out.exr"), b"previous image").unwrap();
    let scene = cbox();
    let mut child = bslc()
        .current_dir(&dir)
        .env("BSLC_TEST_DELAY_BEFORE_WRITE_MS", "20000")
        .args(until_signalled(&scene, "32x32", "path"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_passes(&mut child, &dir.join("run.bslck"), 1);
    signal(&child, "INT");
    // Give the first signal time to end the render and reach the (held) write.
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "exited on the first signal's hold"
    );
    let t0 = Instant::now();
    signal(&child, "INT");
    let (rc, stderr, _) = wait(child);
    assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
    assert_eq!(rc, 130, "{stderr}");
    assert_eq!(
        std::fs::read(dir.join("out.exr")).unwrap(),
        b"previous image"
    );
}

fn render_args<'a>(scene: &'a str, out: &'a str, spp: &'a str) -> Vec<&'a str> {
    vec![
        "render",
        scene,
        "--res",
        "40x30",
        "--integrator",
        "bslc",
        "--spp",
        spp,
        "--seed",
        "11",
        "-o",
        out,
        "--quiet",
    ]
}

/// A render killed with `kill -9` and resumed (on another thread count) to the same total is
/// bit-identical to the uninterrupted render; so is one interrupted by SIGINT and resumed.
#[test]
fn resume_after_kill_is_bit_identical() {
    let dir = scratch("resume");
    let scene = cbox();
    let s = scene.to_str().unwrap();
    let total = "40";
    let reference = wait(spawn(&dir, &render_args(s, "ref.exr", total)));
    assert_eq!(reference.0, 0, "{}", reference.1);
    let (ref_img, ref_meta) = read_exr(&dir.join("ref.exr"));
    assert_eq!(meta(&ref_meta, "spp"), total);
    for (how, sig) in [("kill -9", "KILL"), ("SIGINT", "INT")] {
        let ck = dir.join(format!("{sig}.bslck"));
        let mut args = render_args(s, "out.exr", total);
        let ck_s = ck.to_str().unwrap().to_string();
        args.extend(["--checkpoint", &ck_s, "--checkpoint-every", "0.02"]);
        let mut child = spawn(&dir, &args);
        let seen = wait_for_passes(&mut child, &ck, 3);
        signal(&child, sig);
        let (rc, stderr, _) = wait(child);
        let saved = checkpoint_passes(&ck).unwrap();
        assert!(
            saved >= seen && saved < 40,
            "{how}: checkpoint at {saved} passes (rc {rc}, {stderr})"
        );
        let r = wait(spawn(
            &dir,
            &["render", "--resume", &ck_s, "--threads", "1", "--quiet"],
        ));
        assert_eq!(r.0, 0, "{how}: resume failed: {}", r.1);
        let (img, m) = read_exr(&dir.join("out.exr"));
        assert_eq!(meta(&m, "spp"), total);
        assert!(
            pixels(&img) == pixels(&ref_img),
            "{how}: resumed image (from {saved} passes) differs from the uninterrupted one"
        );
    }
}

/// Resuming with another scene, a changed scene file or another option is refused (exit 2)
/// with a message naming the difference; the output is not written.
#[test]
fn resume_refuses_differences() {
    let dir = scratch("refuse");
    // A copy of the scene folder (small), so that its files can be edited.
    fn copy_dir(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap() {
            let p = e.unwrap().path();
            let t = to.join(p.file_name().unwrap());
            if p.is_dir() {
                copy_dir(&p, &t);
            } else {
                std::fs::copy(&p, &t).unwrap();
            }
        }
    }
    copy_dir(cbox().parent().unwrap(), &dir);
    let copy = std::fs::read_to_string(cbox()).unwrap();
    std::fs::write(dir.join("scene.xml"), &copy).unwrap();
    let mut args = render_args("scene.xml", "out.exr", "3");
    args.extend(["--checkpoint", "c.bslck"]);
    let r = wait(spawn(&dir, &args));
    assert_eq!(r.0, 0, "{}", r.1);
    std::fs::remove_file(dir.join("out.exr")).unwrap();
    let refused = |extra: &[&str], needle: &str| {
        let mut a = vec!["render", "--resume", "c.bslck"];
        a.extend_from_slice(extra);
        let (rc, stderr, _) = wait(spawn(&dir, &a));
        assert_eq!(rc, 2, "{extra:?}: {stderr}");
        assert!(
            stderr.contains(needle),
            "{extra:?}: lacks '{needle}':\n{stderr}"
        );
        assert!(!dir.join("out.exr").exists(), "{extra:?}: wrote the output");
    };
    refused(
        &["--seed", "12"],
        "--seed differs: the checkpoint has '11', this command gives '12'",
    );
    refused(&["--integrator", "lvcbpt"], "--integrator differs");
    refused(&["--res", "40x31"], "--res differs");
    refused(&["-D", "x=1"], "-D");
    std::fs::write(dir.join("other.xml"), &copy).unwrap();
    refused(&["other.xml"], "the scene file differs");
    std::fs::write(
        dir.join("scene.xml"),
        copy.replace("<scene", "<!-- edited -->\n<scene"),
    )
    .unwrap();
    refused(&[], "scene.xml' changed since the checkpoint");
    std::fs::write(dir.join("scene.xml"), &copy).unwrap();
    std::fs::write(
        dir.join("meshes/cbox_floor.obj"),
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    refused(&[], "cbox_floor.obj' changed since the checkpoint");
    std::fs::write(dir.join("c.bslck"), b"BSLC-CHECKPOINT 1\nseed\t1\n\nshort").unwrap();
    refused(&[], "checkpoint 'c.bslck'");
}

/// `--max-memory` refuses an over-budget render (exit 2) before rendering, with the estimate,
/// its main terms and an option that fits; that option then renders.
#[test]
fn memory_limit_refuses_with_a_fitting_option() {
    let dir = scratch("memory");
    let scene = cbox();
    let s = scene.to_str().unwrap();
    let args = [
        "render",
        s,
        "--res",
        "256x256",
        "--integrator",
        "lvcbpt",
        "--spp",
        "1",
        "-o",
        "out.exr",
        "--max-memory",
        "60M",
    ];
    let (rc, stderr, _) = wait(spawn(&dir, &args));
    assert_eq!(rc, 2, "{stderr}");
    for needle in [
        "the render needs about",
        "more than --max-memory of 60.0 MiB",
        "light vertex cache",
        "film (exact totals)",
        "--light-paths ",
    ] {
        assert!(stderr.contains(needle), "lacks '{needle}':\n{stderr}");
    }
    assert!(!dir.join("out.exr").exists());
    let n = stderr
        .split("fewer light paths per pass: --light-paths ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .unwrap()
        .to_string();
    let mut fitting = args.to_vec();
    fitting.extend(["--light-paths", &n, "--quiet"]);
    let (rc, stderr, _) = wait(spawn(&dir, &fitting));
    assert_eq!(rc, 0, "--light-paths {n} should fit: {stderr}");
    assert!(dir.join("out.exr").exists());
}

/// "1.5 MiB" → bytes.
fn parse_shown(s: &str) -> f64 {
    let mut it = s.split_whitespace();
    let v: f64 = it.next().unwrap().parse().unwrap();
    let unit = match it.next().unwrap() {
        "GiB" => 1024.0 * 1024.0 * 1024.0,
        "MiB" => 1024.0 * 1024.0,
        "KiB" => 1024.0,
        _ => 1.0,
    };
    v * unit
}

/// The memory estimate is within 25 % of the measured peak (VmHWM) on three scenes whose peaks
/// are dominated by different terms: the light vertex cache and traced subpaths (lvcbpt), the
/// same with the culling BVH (bslc), and the film with the pass buffers (path, large image).
/// Two passes each: the second light pass runs with the film resident, as in any long render.
#[test]
#[ignore = "long: memory estimate vs measured peak, three renders, ~25 s on 2 busy cores"]
fn memory_estimate_matches_the_measured_peak() {
    if !Path::new("/proc/self/status").exists() {
        eprintln!("skipped: no /proc to measure the peak");
        return;
    }
    let dir = scratch("estimate");
    let scene = cbox();
    let s = scene.to_str().unwrap();
    for (integrator, res) in [
        ("lvcbpt", "320x320"),
        ("bslc", "256x256"),
        ("path", "768x768"),
    ] {
        let (rc, stderr, _) = wait(spawn(
            &dir,
            &[
                "render",
                s,
                "--integrator",
                integrator,
                "--res",
                res,
                "--spp",
                "2",
                "-o",
                "out.exr",
            ],
        ));
        assert_eq!(rc, 0, "{stderr}");
        let line = stderr
            .lines()
            .find_map(|l| l.trim().strip_prefix("memory: estimated peak "))
            .unwrap_or_else(|| panic!("no memory line:\n{stderr}"));
        let (est, measured) = line.split_once(", measured peak ").unwrap();
        let (est, measured) = (parse_shown(est), parse_shown(measured));
        let ratio = est / measured;
        eprintln!(
            "{integrator} {res}: estimate {est:.0} B, measured {measured:.0} B, ratio {ratio:.3}"
        );
        assert!(
            (0.75..=1.25).contains(&ratio),
            "{integrator} {res}: estimate {est} vs measured peak {measured} (ratio {ratio:.3})"
        );
    }
}

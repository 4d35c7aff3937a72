//! Mutation fuzzing without extra dependencies: thousands of randomly mutated versions of the
//! bundled scene XMLs go through `load_str`, rendering of every diagnostic, and every `Props`
//! accessor on every object. The test asserts that nothing panics (a panic fails the test) and that
//! every failed load carries at least one error with a location inside the sources.

mod common;

use bslc_scene::load_str;
use common::accessors::exercise;
use std::path::{Path, PathBuf};

/// xorshift64* (Vigna 2016), seeded: deterministic mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

fn corpus() -> Vec<(PathBuf, String)> {
    fn walk(d: &Path, out: &mut Vec<(PathBuf, String)>) {
        let Ok(rd) = std::fs::read_dir(d) else { return };
        let mut v: Vec<_> = rd.flatten().map(|e| e.path()).collect();
        v.sort();
        for p in v {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|e| e == "xml") {
                if let Ok(t) = std::fs::read_to_string(&p) {
                    out.push((p, t));
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data"),
        &mut out,
    );
    out
}

const CHARS: &[u8] = b"<>/\"'=$&;:, .-+0123456789aexyz\n\t\\!?[]";

fn mutate(rng: &mut Rng, text: &str, self_name: &str) -> String {
    let snippets: Vec<String> = vec![
        "$".into(),
        "$spp".into(),
        "\\$".into(),
        "$$".into(),
        "<ref id=\"white\"/>".into(),
        "<ref id=\"white\" name=\"bsdf\"/>".into(),
        format!("<include filename=\"{self_name}\"/>"),
        "<include filename=\"fragments/base.xml\"/>".into(),
        "<transform name=\"t\"><rotate angle=\"1\"/><lookat origin=\"0,0,0\" target=\"0,0,0\"/></transform>".into(),
        "<matrix value=\"1 2 3\"/>".into(),
        "<spectrum name=\"s\" value=\"400:1, 400:2\"/>".into(),
        "<spectrum name=\"s\" value=\"400:1e308, 800:-1e308\"/>".into(),
        "<spectrum name=\"s\" filename=\"/dev/null\"/>".into(),
        "<spectrum type=\"d65\" name=\"q\"/>".into(),
        "&amp;".into(),
        "&bogus;".into(),
        "<![CDATA[x]]>".into(),
        "<!-- c -->".into(),
        " version=\"0.1\"".into(),
        " name=\"x\"".into(),
        " id=\"white\"".into(),
        " value=\"1e999\"".into(),
        " value=\"nan\"".into(),
        " x=\"1\"".into(),
        "<default name=\"spp\" value=\"$spp\"/>".into(),
        "<alias id=\"white\" as=\"w2\"/>".into(),
        "<path value=\"/\"/>".into(),
        "\u{e9}\u{1F600}".into(),
        "<bsdf type=\"a\" id=\"cyc\"><ref id=\"cyc\"/></bsdf>".into(),
    ];
    let mut b = text.as_bytes().to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = b.len();
        match rng.below(5) {
            0 if len > 0 => {
                let i = rng.below(len);
                b[i] = CHARS[rng.below(CHARS.len())];
            }
            1 if len > 0 => {
                let i = rng.below(len);
                let n = (1 + rng.below(16)).min(len - i);
                b.drain(i..i + n);
            }
            2 if len > 0 => {
                let i = rng.below(len);
                let n = (1 + rng.below(64)).min(len - i);
                let chunk = b[i..i + n].to_vec();
                let at = rng.below(b.len() + 1);
                b.splice(at..at, chunk);
            }
            _ => {
                let s = &snippets[rng.below(snippets.len())];
                let at = rng.below(len + 1);
                b.splice(at..at, s.bytes());
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

fn run(iterations: usize, seed: u64) -> (usize, usize) {
    let corpus = corpus();
    assert!(corpus.len() >= 40, "corpus has {} files", corpus.len());
    let mut rng = Rng(seed);
    let (mut ok, mut failed) = (0, 0);
    for _ in 0..iterations {
        let (path, text) = &corpus[rng.below(corpus.len())];
        let name = path.file_name().and_then(|f| f.to_str()).unwrap_or("x.xml");
        let mutated = mutate(&mut rng, text, name);
        match load_str(&mutated, path, &[("spp".into(), "4".into())]) {
            Ok((scene, warnings)) => {
                ok += 1;
                for w in &warnings {
                    let _ = w.render(&scene.sources);
                }
                exercise(&scene);
            }
            Err(e) => {
                failed += 1;
                assert!(e.errors().next().is_some(), "failed load without an error");
                let rendered = e.render();
                assert!(!rendered.is_empty());
                for d in e.errors() {
                    if let Some(s) = d.span {
                        assert!(
                            (s.end as usize) <= e.sources.text(s.file).len() && s.start <= s.end,
                            "span out of range: {s:?} for {}",
                            d.message
                        );
                    }
                }
            }
        }
    }
    (ok, failed)
}

#[test]
fn mutated_scenes_never_panic() {
    let (ok, failed) = run(20_000, 0x9E37_79B9_7F4A_7C15);
    // Both outcomes must be exercised for the test to mean anything.
    assert!(ok > 100 && failed > 100, "ok {ok}, failed {failed}");
}

/// Extra tier: a longer run with another seed (`cargo test -- --ignored`).
#[test]
#[ignore = "long: more XML mutations with another seed (< 1 min)"]
fn mutated_scenes_never_panic_long() {
    let (ok, failed) = run(300_000, 0xD1B5_4A32_D192_ED03);
    assert!(ok > 1000 && failed > 1000, "ok {ok}, failed {failed}");
}

//! Error decomposition AOVs of `lvcbpt` and `bslc` (option `decompose`; issue 11 item 4,
//! docs/culling.md "What culling leaves: error by technique and path class").
//!
//! Every camera-side contribution that enters the pixel value is also added, with the same
//! weighted value, to exactly one *technique* channel and exactly one *path-class* channel, so
//! that (per pixel, up to float rounding) Σ technique channels = Σ class channels = the image
//! minus its light-tracing (t = 1) splats, which cannot be AOVs (they land in other pixels). The
//! script tools/decompose.py gets the light-tracing image as the remainder.
//!
//! Techniques (docs/algorithm.md §c): `dec_hit` (s = 0, emitter hits, environment included),
//! `dec_nee` (s = 1), `dec_conn` (regular cache connections, s ≥ 2, their n_VC/c_s share of the
//! combined count) and `dec_cull` (the backward-culling technique's own connections, the
//! n_extra/c_s share; zero in `lvcbpt`).
//!
//! Path classes: the path's vertices from the eye, E, then one label per interior vertex, then L: S
//! for a delta (specular) vertex, G for a culling-eligible glossy vertex (a GGX reflection lobe
//! with max(α_u, α_v) ≤ α_max, or a rough-dielectric GGX transmission lobe with α ≤ α_max — the
//! eligibility of `bslc`'s `eye_lobe`, docs/algorithm.md §b.3, with `bslc`'s `alpha_max`, or its
//! default 0.15 in `lvcbpt`), D otherwise. One channel `cls_<signature>` per signature of k ≤
//! `decompose_depth` segments (3^(k−1) of length k: E L, E D L, E G L, E S L, …) and `cls_other`
//! for longer paths. `decompose_prefix` (e.g. "EG") enumerates only the signatures that start with
//! it (the others go to `cls_other`), so that longer paths fit in the channel budget where every
//! visible path starts the same way (sdg: the camera sees only the mirror). The class is a label of
//! the *path*, the same for every technique that samples it, so a class channel is the whole
//! MIS-combined estimate of that path space.
//!
//! Cost when off: the settings hold `None`, no channel exists, and every hook below is behind one
//! `Option` test (the default render stays bit-identical; tools/bit_identity.sh).

use super::vertex::{Vertex, VertexKind};
use crate::integrator::Technique;
use crate::scene::Scene;
use bslc_math::Rgb;

/// Names of the technique channels (without `.R/.G/.B`).
pub const TECH_NAMES: [&str; 4] = ["dec_hit", "dec_nee", "dec_conn", "dec_cull"];

/// Largest number of enumerated labels after the prefix (3⁴ = 81 signatures of the longest
/// length; 122 classes, 378 channels in all: the film keeps at most 1024).
pub const MAX_FREE: u32 = 5;
/// Largest `decompose_depth`.
pub const MAX_DEPTH: u32 = 12;

/// Interior-vertex labels of a (sub)path: `n` labels in base 3 (D = 0, G = 1, S = 2), the first
/// (eye-most) one most significant. `n` saturates at [`Code::LONG`]: such paths are "other".
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Code {
    pub v: u64,
    pub n: u32,
}

impl Code {
    /// Label count from which a code stops tracking its value (3^LONG < 2⁶⁴).
    pub const LONG: u32 = 40;

    /// This code followed by one more label `d` (0..3).
    #[inline]
    pub fn push(self, d: u64) -> Code {
        if self.n >= Self::LONG {
            return self;
        }
        Code {
            v: self.v * 3 + d,
            n: self.n + 1,
        }
    }

    /// This (eye-side) prefix followed by the light-side labels `suffix` (already ordered from
    /// the connection toward the light).
    #[inline]
    pub fn join(self, suffix: Code) -> Code {
        if self.n + suffix.n >= Self::LONG {
            return Code {
                v: 0,
                n: Self::LONG,
            };
        }
        Code {
            v: self.v * 3u64.pow(suffix.n) + suffix.v,
            n: self.n + suffix.n,
        }
    }
}

/// The decomposition settings: depth of the enumerated classes, α_max of the G label, and the
/// offset of the first channel in the AOV array (after the strategy images).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decompose {
    pub depth: u32,
    /// Labels every enumerated class starts with (after E); empty: all classes.
    pub prefix: Code,
    pub alpha_max: f32,
    pub base: usize,
}

impl Decompose {
    /// Number of path classes (enumerated signatures + "other").
    pub fn classes(&self) -> usize {
        (0..self.free()).map(|n| 3usize.pow(n)).sum::<usize>() + 1
    }

    /// Enumerated label count after the prefix: paths of n labels with prefix ≤ n < depth.
    fn free(&self) -> u32 {
        self.depth.saturating_sub(self.prefix.n)
    }

    /// Parses a prefix signature "E" followed by D, G, S letters.
    pub fn parse_prefix(sig: &str) -> Option<Code> {
        let rest = sig.strip_prefix('E')?;
        let mut c = Code::default();
        for ch in rest.chars() {
            c = c.push(match ch {
                'D' => 0,
                'G' => 1,
                'S' => 2,
                _ => return None,
            });
        }
        Some(c)
    }

    /// Signature of class `c` ("EDGL", …; "other" for the last).
    pub fn class_name(&self, c: usize) -> String {
        let mut rest = c;
        for n in 0..self.free() {
            let m = 3usize.pow(n);
            if rest < m {
                let mut s = String::from("E");
                for j in (0..self.prefix.n).rev() {
                    s.push(['D', 'G', 'S'][(self.prefix.v / 3u64.pow(j)) as usize % 3]);
                }
                for j in (0..n).rev() {
                    s.push(['D', 'G', 'S'][(rest / 3usize.pow(j)) % 3]);
                }
                s.push('L');
                return s;
            }
            rest -= m;
        }
        "other".into()
    }

    /// Channel names (RGB per technique, then per class).
    pub fn names(&self) -> Vec<String> {
        let mut out = Vec::new();
        let stems = TECH_NAMES
            .iter()
            .map(|s| s.to_string())
            .chain((0..self.classes()).map(|c| format!("cls_{}", self.class_name(c))));
        for stem in stems {
            for ch in ["R", "G", "B"] {
                out.push(format!("{stem}.{ch}"));
            }
        }
        out
    }

    /// Class index of a path with interior labels `code`.
    #[inline]
    pub fn class_of(&self, code: Code) -> usize {
        let other = self.classes() - 1;
        if code.n >= self.depth || code.n < self.prefix.n {
            return other;
        }
        let tail = code.n - self.prefix.n;
        let m = 3u64.pow(tail);
        if code.v / m != self.prefix.v {
            return other;
        }
        (0..tail).map(|n| 3usize.pow(n)).sum::<usize>() + (code.v % m) as usize
    }

    /// Label of vertex `v` (0 = D, 1 = G, 2 = S); endpoints are never labelled.
    pub fn label(&self, scene: &Scene, v: &Vertex) -> u64 {
        if v.delta() {
            return 2;
        }
        if v.kind != VertexKind::Surface {
            return 0;
        }
        let Some(shape) = scene.shapes.get(v.its.shape as usize) else {
            return 0;
        };
        let Some(mat) = scene.materials.get(shape.material as usize) else {
            return 0;
        };
        let bsdf = mat.bsdf(v.its.uv);
        let glossy = match bsdf.ggx_transmission_lobe() {
            Some(g) => g.alpha <= self.alpha_max,
            None => bsdf
                .ggx_reflection_lobe()
                .is_some_and(|g| g.alpha_u.max(g.alpha_v) <= self.alpha_max),
        };
        u64::from(glossy)
    }

    /// Adds the weighted contribution `v` of technique `tech` on a path with interior labels
    /// `code` to its technique and class channels. The camera-side techniques of `lvc` are
    /// Hit, Nee, Connection and Culling; the others have no channel and are not recorded
    /// (light tracing is the remainder; `vcm`'s merging rejects the option).
    #[inline]
    pub fn record(&self, aovs: &mut [f32], tech: Technique, code: Code, v: Rgb) {
        let k = match tech {
            Technique::Hit => 0,
            Technique::Nee => 1,
            Technique::Connection => 2,
            Technique::Culling => 3,
            _ => return,
        };
        let t = self.base + 3 * k;
        let c = self.base + 3 * (TECH_NAMES.len() + self.class_of(code));
        for o in [t, c] {
            aovs[o] += v.x;
            aovs[o + 1] += v.y;
            aovs[o + 2] += v.z;
        }
    }

    /// Light-side label codes of the vertices of one light subpath `path` (y_0 first): for y_j,
    /// the labels of y_j, y_{j−1}, …, y_1 (y_0 is the endpoint L), as the suffix of a path that
    /// connects to y_j.
    pub fn light_codes(&self, scene: &Scene, path: &[Vertex], out: &mut Vec<Code>) {
        let mut code = Code::default();
        for (j, y) in path.iter().enumerate() {
            if j > 0 {
                // Prepending y_j: it becomes the most significant label.
                code = if code.n >= Code::LONG - 1 {
                    Code {
                        v: 0,
                        n: Code::LONG,
                    }
                } else {
                    Code {
                        v: self.label(scene, y) * 3u64.pow(code.n) + code.v,
                        n: code.n + 1,
                    }
                };
            }
            out.push(code);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_indices_match_names() {
        let d = Decompose {
            depth: 4,
            prefix: Code::default(),
            alpha_max: 0.15,
            base: 0,
        };
        assert_eq!(d.classes(), 1 + 3 + 9 + 27 + 1);
        // E G S S L: labels G, S, S.
        let code = Code::default().push(1).push(2).push(2);
        assert_eq!(d.class_name(d.class_of(code)), "EGSSL");
        let code = Code::default().push(1).join(Code { v: 2 * 3, n: 2 });
        assert_eq!(d.class_name(d.class_of(code)), "EGSDL");
        assert_eq!(d.class_name(d.class_of(Code::default())), "EL");
        let long = Code::default().push(0).push(0).push(0).push(0);
        assert_eq!(d.class_name(d.class_of(long)), "other");
        let names: Vec<String> = (0..d.classes()).map(|c| d.class_name(c)).collect();
        let mut uniq = names.clone();
        uniq.sort();
        uniq.dedup();
        assert_eq!(uniq.len(), names.len());
        assert_eq!(d.names().len(), 3 * (4 + d.classes()));
        // With the prefix "EG", depth 6: 1 + 3 + 9 + 27 + 81 classes of EG…, then other.
        let eg = Decompose {
            depth: 6,
            prefix: Decompose::parse_prefix("EG").unwrap(),
            ..d
        };
        assert_eq!(eg.classes(), 122);
        let path = Code::default().push(1).push(0).push(1).push(2).push(2);
        assert_eq!(eg.class_name(eg.class_of(path)), "EGDGSSL");
        assert_eq!(eg.class_name(eg.class_of(Code::default().push(1))), "EGL");
        let not_eg = Code::default().push(0).push(1);
        assert_eq!(eg.class_name(eg.class_of(not_eg)), "other");
        assert_eq!(eg.class_name(eg.class_of(Code::default())), "other");
        assert!(Decompose::parse_prefix("GX").is_none());
        assert!(Decompose::parse_prefix("EGX").is_none());
    }
}

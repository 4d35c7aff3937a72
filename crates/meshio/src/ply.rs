//! Stanford PLY, our own reader (ascii, binary little and big endian).
//!
//! Why not the `ply-rs-bw` crate: it reports no element positions in its errors and reads
//! every element into generic property maps (39 ms for the 1.3 MB bunny.ply against 3 ms here,
//! release build). It did not panic in a 2000-case truncation/mutation run (nor did `tobj` on
//! OBJ), so the switch is for diagnostics and speed, not safety. Binary vertex data of fixed
//! record size is decoded with a fixed-stride loop straight over the file bytes.
//!
//! Semantics (those of Mitsuba 3's `ply` shape, plus polygons):
//! - `vertex` element: `x, y, z` required; `nx, ny, nz` optional (all three); texture
//!   coordinates from the first pair present among `u,v`, `texture_u,texture_v`, `s,t`,
//!   `texture_s,texture_t`, not flipped. Any scalar type is accepted and converted to `f32`.
//! - `face` element: list `vertex_indices` or `vertex_index` with any count / item types;
//!   polygons are fan-triangulated (0,1,2), (0,2,3), ...; fewer than 3 corners is an error.
//! - Other properties and elements (colours, `edge`, `material`, ...) are skipped correctly,
//!   lists included.
//! - ascii records are read as a token stream (line breaks are not significant); errors give
//!   the line. Binary errors give the element index. Counts in the header are checked against
//!   the bytes present before anything is allocated for them.

use crate::error::{Location, MeshError, MeshErrorKind};
use crate::Mesh;
use glam::{Vec2, Vec3};
use std::path::Path;

/// Loads a PLY file (see the module doc).
pub fn load_ply(path: impl AsRef<Path>) -> Result<Mesh, MeshError> {
    let path = path.as_ref();
    let bytes = crate::read_file(path)?;
    parse_ply(path, &bytes)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// Decodes one value from the start of `b` (`None` if `b` is too short).
    #[inline]
    fn read(self, b: &[u8], big_endian: bool) -> Option<f64> {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b.get(..$n)?.try_into().ok()?;
                (if big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        Some(match self {
            Scalar::I8 => *b.first()? as i8 as f64,
            Scalar::U8 => *b.first()? as f64,
            Scalar::I16 => rd!(i16, 2),
            Scalar::U16 => rd!(u16, 2),
            Scalar::I32 => rd!(i32, 4),
            Scalar::U32 => rd!(u32, 4),
            Scalar::F32 => rd!(f32, 4),
            Scalar::F64 => rd!(f64, 8),
        })
    }
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: Kind,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

impl Element {
    fn find_scalar(&self, name: &str) -> Option<usize> {
        self.props
            .iter()
            .position(|p| p.name == name && matches!(p.kind, Kind::Scalar(_)))
    }

    /// Record size if no property is a list.
    fn fixed_stride(&self) -> Option<usize> {
        self.props
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(s) => Some(s.size()),
                Kind::List { .. } => None,
            })
            .sum()
    }

    fn plural(&self) -> String {
        match self.name.as_str() {
            "vertex" => "vertices".into(),
            "face" => "faces".into(),
            n => format!("'{n}' elements"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Ascii,
    Binary { big_endian: bool },
}

struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Offset of the first data byte.
    data_start: usize,
    /// Number of header lines (ascii data starts on the next line).
    lines: usize,
}

fn parse_err(path: &Path, line: usize, msg: impl Into<String>) -> MeshError {
    MeshError::new(path, Location::Line(line), MeshErrorKind::Parse, msg)
}

fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header, MeshError> {
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if pos >= bytes.len() {
            return Err(MeshError::new(
                path,
                Location::File,
                MeshErrorKind::Truncated,
                "truncated: header has no end_header line",
            ));
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |e| pos + e);
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        line_no += 1;
        let text = std::str::from_utf8(raw)
            .map_err(|_| parse_err(path, line_no, "header line is not text"))?;
        let mut tok = text.split_ascii_whitespace();
        let first = tok.next().unwrap_or("");
        if line_no == 1 {
            if first != "ply" || tok.next().is_some() {
                return Err(parse_err(
                    path,
                    1,
                    "not a PLY file (first line is not 'ply')",
                ));
            }
            continue;
        }
        match first {
            "" | "comment" | "obj_info" => {}
            "format" => {
                let f = match tok.next() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::Binary { big_endian: false },
                    Some("binary_big_endian") => Format::Binary { big_endian: true },
                    other => {
                        return Err(parse_err(
                            path,
                            line_no,
                            format!("unknown PLY format {other:?}"),
                        ))
                    }
                };
                format = Some(f);
            }
            "element" => {
                let (Some(name), Some(count)) = (tok.next(), tok.next()) else {
                    return Err(parse_err(
                        path,
                        line_no,
                        "element line needs a name and a count",
                    ));
                };
                let count: usize = count.parse().map_err(|_| {
                    parse_err(path, line_no, format!("bad element count '{count}'"))
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            "property" => {
                let Some(el) = elements.last_mut() else {
                    return Err(parse_err(path, line_no, "property before any element"));
                };
                let ty = tok.next().unwrap_or("");
                let bad =
                    |t: &str| parse_err(path, line_no, format!("unknown property type '{t}'"));
                let kind = if ty == "list" {
                    let c = tok.next().unwrap_or("");
                    let i = tok.next().unwrap_or("");
                    let count = Scalar::parse(c).ok_or_else(|| bad(c))?;
                    let item = Scalar::parse(i).ok_or_else(|| bad(i))?;
                    if !count.is_integer() {
                        return Err(parse_err(
                            path,
                            line_no,
                            "list count type must be an integer",
                        ));
                    }
                    Kind::List { count, item }
                } else {
                    Kind::Scalar(Scalar::parse(ty).ok_or_else(|| bad(ty))?)
                };
                let Some(name) = tok.next() else {
                    return Err(parse_err(path, line_no, "property without a name"));
                };
                el.props.push(Property {
                    name: name.to_string(),
                    kind,
                });
            }
            "end_header" => break,
            other => {
                return Err(parse_err(
                    path,
                    line_no,
                    format!("unknown header keyword '{other}'"),
                ))
            }
        }
    }
    let format = format.ok_or_else(|| parse_err(path, line_no, "header has no format line"))?;
    Ok(Header {
        format,
        elements,
        data_start: pos,
        lines: line_no,
    })
}

/// Why reading a record failed.
enum RecErr {
    Truncated,
    Parse(String),
}

/// Yields the values of one element record at a time, from binary or ascii data.
trait Records {
    /// Reads one record: scalar property `k` into `scalars[k]`, the items of list property
    /// `want_list` into `list`; other lists are skipped.
    fn record(
        &mut self,
        props: &[Property],
        scalars: &mut [f64],
        want_list: Option<usize>,
        list: &mut Vec<f64>,
    ) -> Result<(), RecErr> {
        for (k, p) in props.iter().enumerate() {
            match p.kind {
                Kind::Scalar(s) => scalars[k] = self.value(s)?,
                Kind::List { count, item } => {
                    let n = list_count(self.value(count)?)?;
                    if want_list == Some(k) {
                        list.clear();
                        for _ in 0..n {
                            list.push(self.value(item)?);
                        }
                    } else {
                        self.skip_list(n, item)?;
                    }
                }
            }
        }
        Ok(())
    }
    /// Reads one value of type `s`.
    fn value(&mut self, s: Scalar) -> Result<f64, RecErr>;
    /// Passes over a list of `n` items of type `item` that is not wanted.
    fn skip_list(&mut self, n: usize, item: Scalar) -> Result<(), RecErr>;
    fn location(&self, element: &'static str, index: usize) -> Location;
    fn remaining(&self) -> usize;
}

struct Binary<'a> {
    data: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl Binary<'_> {
    #[inline]
    fn read_value(&mut self, s: Scalar) -> Result<f64, RecErr> {
        let v = self
            .data
            .get(self.pos..)
            .and_then(|b| s.read(b, self.big_endian))
            .ok_or(RecErr::Truncated)?;
        self.pos += s.size();
        Ok(v)
    }
}

impl Records for Binary<'_> {
    #[inline]
    fn value(&mut self, s: Scalar) -> Result<f64, RecErr> {
        self.read_value(s)
    }

    fn skip_list(&mut self, n: usize, item: Scalar) -> Result<(), RecErr> {
        let skip = n.checked_mul(item.size()).ok_or(RecErr::Truncated)?;
        if self.data.len() - self.pos < skip {
            return Err(RecErr::Truncated);
        }
        self.pos += skip;
        Ok(())
    }

    fn location(&self, element: &'static str, index: usize) -> Location {
        Location::Element(element, index)
    }

    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }
}

fn list_count(v: f64) -> Result<usize, RecErr> {
    if v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64 {
        Ok(v as usize)
    } else {
        Err(RecErr::Parse(format!("bad list count {v}")))
    }
}

struct Ascii<'a> {
    data: &'a [u8],
    pos: usize,
    line: usize,
}

impl Ascii<'_> {
    fn token(&mut self) -> Option<&[u8]> {
        while self.pos < self.data.len() && self.data[self.pos].is_ascii_whitespace() {
            if self.data[self.pos] == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
        let start = self.pos;
        while self.pos < self.data.len() && !self.data[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        (start < self.pos).then(|| &self.data[start..self.pos])
    }

    fn read_value(&mut self, s: Scalar) -> Result<f64, RecErr> {
        let t = self.token().ok_or(RecErr::Truncated)?;
        let v: f64 = std::str::from_utf8(t)
            .ok()
            .and_then(|x| x.parse().ok())
            .ok_or_else(|| {
                RecErr::Parse(format!(
                    "cannot parse number '{}'",
                    String::from_utf8_lossy(t)
                ))
            })?;
        if s.is_integer() && v.fract() != 0.0 {
            return Err(RecErr::Parse(format!("'{v}' is not an integer")));
        }
        Ok(v)
    }
}

impl Records for Ascii<'_> {
    fn value(&mut self, s: Scalar) -> Result<f64, RecErr> {
        self.read_value(s)
    }

    /// ASCII lists are read through (each item must still parse).
    fn skip_list(&mut self, n: usize, item: Scalar) -> Result<(), RecErr> {
        for _ in 0..n {
            self.value(item)?;
        }
        Ok(())
    }

    fn location(&self, _element: &'static str, _index: usize) -> Location {
        Location::Line(self.line)
    }

    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }
}

/// What a vertex element gives.
#[derive(Default)]
struct Vertices {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    uvs: Option<Vec<Vec2>>,
}

struct Layout {
    pos: [usize; 3],
    normal: Option<[usize; 3]>,
    uv: Option<[usize; 2]>,
}

fn vertex_layout(path: &Path, el: &Element) -> Result<Layout, MeshError> {
    let f = |n: &str| el.find_scalar(n);
    let (Some(x), Some(y), Some(z)) = (f("x"), f("y"), f("z")) else {
        return Err(MeshError::new(
            path,
            Location::File,
            MeshErrorKind::Parse,
            "vertex element lacks scalar x, y, z",
        ));
    };
    let normal = match (f("nx"), f("ny"), f("nz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let uv = [
        ("u", "v"),
        ("texture_u", "texture_v"),
        ("s", "t"),
        ("texture_s", "texture_t"),
    ]
    .iter()
    .find_map(|(a, b)| Some([f(a)?, f(b)?]));
    Ok(Layout {
        pos: [x, y, z],
        normal,
        uv,
    })
}

/// Message text for record `index` of `element`: ascii locations are lines, so the element and
/// index go into the message; binary locations already name them.
fn record_msg(loc: &Location, element: &str, index: usize, msg: &str) -> String {
    match loc {
        Location::Line(_) => format!("{element} {index}: {msg}"),
        _ => msg.to_string(),
    }
}

fn element_error(
    path: &Path,
    loc: Location,
    el: &Element,
    index: usize,
    got: usize,
    e: RecErr,
) -> MeshError {
    match e {
        RecErr::Truncated => MeshError::new(
            path,
            Location::File,
            MeshErrorKind::Truncated,
            format!(
                "truncated: expected {} {}, file ends after {got}",
                el.count,
                el.plural()
            ),
        ),
        RecErr::Parse(m) => {
            let msg = record_msg(&loc, &el.name, index, &m);
            MeshError::new(path, loc, MeshErrorKind::Parse, msg)
        }
    }
}

/// Smallest number of bytes one record can take (for the up-front truncation check and to cap
/// allocations by what the file can hold).
fn min_record_bytes(el: &Element, format: Format) -> usize {
    match format {
        Format::Ascii => el.props.len().max(1) * 2,
        Format::Binary { .. } => el
            .props
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(s) => s.size(),
                Kind::List { count, .. } => count.size(),
            })
            .sum::<usize>()
            .max(1),
    }
}

fn read_vertices(
    path: &Path,
    el: &Element,
    src: &mut dyn Records,
    format: Format,
    data: &[u8],
    data_pos: &mut usize,
) -> Result<Vertices, MeshError> {
    let lay = vertex_layout(path, el)?;
    let cap = el
        .count
        .min(src.remaining() / min_record_bytes(el, format) + 1);
    let mut out = Vertices {
        positions: Vec::with_capacity(cap),
        normals: lay.normal.map(|_| Vec::with_capacity(cap)),
        uvs: lay.uv.map(|_| Vec::with_capacity(cap)),
    };
    // Fast path: binary records of fixed size are decoded straight from the file bytes.
    if let (Format::Binary { big_endian }, Some(stride)) = (format, el.fixed_stride()) {
        let mut offsets = Vec::with_capacity(el.props.len());
        let mut o = 0;
        for p in &el.props {
            offsets.push(o);
            if let Kind::Scalar(s) = p.kind {
                o += s.size();
            }
        }
        let field = |k: usize| match el.props[k].kind {
            Kind::Scalar(s) => (offsets[k], s),
            Kind::List { .. } => (0, Scalar::U8), // unreachable: fixed stride has no lists
        };
        let px = lay.pos.map(field);
        let nx = lay.normal.map(|n| n.map(field));
        let uvx = lay.uv.map(|u| u.map(field));
        let body = data.get(*data_pos..).unwrap_or(&[]);
        let available = body.len() / stride.max(1);
        if available < el.count {
            return Err(MeshError::new(
                path,
                Location::File,
                MeshErrorKind::Truncated,
                format!(
                    "truncated: expected {} vertices, file ends after {available}",
                    el.count
                ),
            ));
        }
        let get = |rec: &[u8], (off, s): (usize, Scalar)| {
            rec.get(off..)
                .and_then(|b| s.read(b, big_endian))
                .unwrap_or(f64::NAN) as f32
        };
        for rec in body.chunks_exact(stride.max(1)).take(el.count) {
            out.positions
                .push(Vec3::new(get(rec, px[0]), get(rec, px[1]), get(rec, px[2])));
            if let (Some(n), Some(v)) = (nx, out.normals.as_mut()) {
                v.push(Vec3::new(get(rec, n[0]), get(rec, n[1]), get(rec, n[2])));
            }
            if let (Some(u), Some(v)) = (uvx, out.uvs.as_mut()) {
                v.push(Vec2::new(get(rec, u[0]), get(rec, u[1])));
            }
        }
        *data_pos += stride * el.count;
        return Ok(out);
    }
    let mut scalars = vec![0.0f64; el.props.len()];
    let mut list = Vec::new();
    for i in 0..el.count {
        src.record(&el.props, &mut scalars, None, &mut list)
            .map_err(|e| element_error(path, src.location("vertex", i), el, i, i, e))?;
        let g = |k: usize| scalars[k] as f32;
        out.positions
            .push(Vec3::new(g(lay.pos[0]), g(lay.pos[1]), g(lay.pos[2])));
        if let (Some(n), Some(v)) = (lay.normal, out.normals.as_mut()) {
            v.push(Vec3::new(g(n[0]), g(n[1]), g(n[2])));
        }
        if let (Some(u), Some(v)) = (lay.uv, out.uvs.as_mut()) {
            v.push(Vec2::new(g(u[0]), g(u[1])));
        }
    }
    Ok(out)
}

fn read_faces(
    path: &Path,
    el: &Element,
    src: &mut dyn Records,
    format: Format,
    vertex_count: usize,
) -> Result<Vec<[u32; 3]>, MeshError> {
    let list_prop = ["vertex_indices", "vertex_index"]
        .iter()
        .find_map(|n| {
            el.props
                .iter()
                .position(|p| p.name == *n && matches!(p.kind, Kind::List { .. }))
        })
        .ok_or_else(|| {
            MeshError::new(
                path,
                Location::File,
                MeshErrorKind::Parse,
                "face element has no list vertex_indices / vertex_index",
            )
        })?;
    let cap = el
        .count
        .min(src.remaining() / min_record_bytes(el, format) + 1);
    let mut tris = Vec::with_capacity(cap);
    let mut scalars = vec![0.0f64; el.props.len()];
    let mut list = Vec::with_capacity(8);
    let mut idx: Vec<u32> = Vec::with_capacity(8);
    for i in 0..el.count {
        src.record(&el.props, &mut scalars, Some(list_prop), &mut list)
            .map_err(|e| element_error(path, src.location("face", i), el, i, i, e))?;
        let loc = || src.location("face", i);
        if list.len() < 3 {
            let msg = record_msg(
                &loc(),
                "face",
                i,
                &format!("polygon with {} vertices", list.len()),
            );
            return Err(MeshError::new(path, loc(), MeshErrorKind::Parse, msg));
        }
        idx.clear();
        for &v in &list {
            if !(v >= 0.0 && v < vertex_count as f64 && v.fract() == 0.0) {
                let msg = record_msg(
                    &loc(),
                    "face",
                    i,
                    &format!("vertex index {v} out of range ({vertex_count} vertices)"),
                );
                return Err(MeshError::new(
                    path,
                    loc(),
                    MeshErrorKind::IndexOutOfRange,
                    msg,
                ));
            }
            idx.push(v as u32);
        }
        for k in 2..idx.len() {
            tris.push([idx[0], idx[k - 1], idx[k]]);
        }
    }
    Ok(tris)
}

fn skip_element(
    path: &Path,
    el: &Element,
    src: &mut dyn Records,
    format: Format,
    data_pos: &mut usize,
) -> Result<(), MeshError> {
    if el.props.is_empty() {
        // Records of nothing: any count is consumed without reading (and without looping).
        return Ok(());
    }
    if let (Format::Binary { .. }, Some(stride)) = (format, el.fixed_stride()) {
        let need = stride
            .checked_mul(el.count)
            .filter(|&n| n <= src.remaining());
        let Some(need) = need else {
            let got = src.remaining() / stride.max(1);
            return Err(element_error(
                path,
                Location::File,
                el,
                got,
                got,
                RecErr::Truncated,
            ));
        };
        *data_pos += need;
        return Ok(());
    }
    let mut scalars = vec![0.0f64; el.props.len()];
    let mut list = Vec::new();
    for i in 0..el.count {
        src.record(&el.props, &mut scalars, None, &mut list)
            .map_err(|e| element_error(path, src.location("element", i), el, i, i, e))?;
    }
    Ok(())
}

/// Parses PLY data held in memory; `path` is used for messages only.
pub fn parse_ply(path: &Path, bytes: &[u8]) -> Result<Mesh, MeshError> {
    let header = parse_header(path, bytes)?;
    let vertex_count = header
        .elements
        .iter()
        .find(|e| e.name == "vertex")
        .map(|e| e.count)
        .ok_or_else(|| {
            MeshError::new(
                path,
                Location::File,
                MeshErrorKind::Parse,
                "no vertex element",
            )
        })?;
    let mut verts = None;
    let mut tris = None;
    let mut pos = header.data_start;
    let data = bytes;
    for el in &header.elements {
        // Each element gets a fresh view of the data from the current position; binary fast
        // paths advance `pos` themselves, the record readers advance their own cursor.
        // `run!(reader)`: the element read with that record reader, (the reader's end, result).
        macro_rules! run {
            ($src:expr) => {{
                let mut src = $src;
                let r = process(
                    path,
                    el,
                    &mut src,
                    header.format,
                    data,
                    &mut pos,
                    vertex_count,
                    &mut verts,
                    &mut tris,
                );
                (src.pos, r)
            }};
        }
        let (used, result) = match header.format {
            Format::Binary { big_endian } => run!(Binary {
                data,
                pos,
                big_endian,
            }),
            Format::Ascii => {
                // Line numbers continue across elements.
                let line = ascii_line_at(data, header.data_start, pos, header.lines);
                run!(Ascii { data, pos, line })
            }
        };
        result?;
        pos = pos.max(used);
    }
    let v: Vertices = verts.unwrap_or_default();
    let mut mesh = Mesh {
        positions: v.positions,
        normals: v.normals,
        uvs: v.uvs,
        triangles: tris.unwrap_or_default(),
    };
    mesh.validate(path)?;
    Ok(mesh)
}

/// The 1-based line number of byte `pos` of ascii data that starts after `header_lines` lines.
fn ascii_line_at(data: &[u8], start: usize, pos: usize, header_lines: usize) -> usize {
    header_lines
        + 1
        + data[start..pos.min(data.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
}

#[allow(clippy::too_many_arguments)]
fn process(
    path: &Path,
    el: &Element,
    src: &mut dyn Records,
    format: Format,
    data: &[u8],
    pos: &mut usize,
    vertex_count: usize,
    verts: &mut Option<Vertices>,
    tris: &mut Option<Vec<[u32; 3]>>,
) -> Result<(), MeshError> {
    match el.name.as_str() {
        "vertex" if verts.is_none() => {
            *verts = Some(read_vertices(path, el, src, format, data, pos)?)
        }
        "face" if tris.is_none() => *tris = Some(read_faces(path, el, src, format, vertex_count)?),
        _ => skip_element(path, el, src, format, pos)?,
    }
    Ok(())
}

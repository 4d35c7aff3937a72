//! Source files and byte spans.
//!
//! Every scene file read by the parser (the main file and each `<include>` occurrence) is stored in a
//! [`SourceMap`] with its text, so that diagnostics can quote the offending line long after parsing.
//! Conventions: a [`Span`] is a half-open byte range `start..end` into the text of one file; lines and
//! columns reported to users are 1-based, and columns count characters (not bytes), as rustc does.

use std::path::{Path, PathBuf};

/// Index of a file in a [`SourceMap`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FileId(pub u32);

/// A byte range in one source file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Span {
    pub file: FileId,
    pub start: u32,
    pub end: u32,
}

impl Span {
    pub fn new(file: FileId, range: std::ops::Range<usize>) -> Span {
        // Scene files larger than 4 GiB are not supported; saturate instead of wrapping.
        let clamp = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
        Span {
            file,
            start: clamp(range.start),
            end: clamp(range.end.max(range.start)),
        }
    }
}

/// One loaded source file.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// Path as given or resolved (for `load_str`, the virtual path).
    pub path: PathBuf,
    pub text: String,
    /// Byte offsets of the first byte of each line.
    line_starts: Vec<usize>,
}

impl SourceFile {
    fn new(path: PathBuf, text: String) -> SourceFile {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        SourceFile {
            path,
            text,
            line_starts,
        }
    }

    /// Zero-based line index containing byte `offset` (clamped to the text).
    fn line_index(&self, offset: usize) -> usize {
        match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        }
    }

    /// The text of zero-based line `line`, without its line terminator.
    fn line_text(&self, line: usize) -> &str {
        let start = self
            .line_starts
            .get(line)
            .copied()
            .unwrap_or(self.text.len());
        let end = self
            .line_starts
            .get(line + 1)
            .map(|e| e.saturating_sub(1))
            .unwrap_or(self.text.len());
        let s = self.text.get(start..end.max(start)).unwrap_or("");
        s.strip_suffix('\r').unwrap_or(s)
    }

    /// Largest char boundary not above `offset`.
    fn floor_boundary(&self, offset: usize) -> usize {
        let mut o = offset.min(self.text.len());
        while o > 0 && !self.text.is_char_boundary(o) {
            o -= 1;
        }
        o
    }

    /// 1-based (line, column) of byte `offset`; the column counts characters.
    pub fn line_col(&self, offset: usize) -> (u32, u32) {
        let offset = self.floor_boundary(offset);
        let line = self.line_index(offset);
        let start = self.line_starts[line].min(offset);
        let col = self
            .text
            .get(start..offset)
            .map_or(0, |s| s.chars().count());
        (line as u32 + 1, col as u32 + 1)
    }

    /// Byte offset of a 1-based (line, character column) position, clamped to the text.
    pub fn offset_of(&self, line: u32, col: u32) -> usize {
        let li = (line.max(1) - 1) as usize;
        let Some(&start) = self.line_starts.get(li) else {
            return self.text.len();
        };
        let text = self.line_text(li);
        let skip = (col.max(1) - 1) as usize;
        let bytes: usize = text.chars().take(skip).map(char::len_utf8).sum();
        start + bytes
    }
}

/// All source files of one loaded scene.
#[derive(Clone, Debug, Default)]
pub struct SourceMap {
    files: Vec<SourceFile>,
}

impl SourceMap {
    pub fn new() -> SourceMap {
        SourceMap::default()
    }

    /// Adds a file and returns its id.
    pub fn add(&mut self, path: PathBuf, text: String) -> FileId {
        let id = FileId(self.files.len() as u32);
        self.files.push(SourceFile::new(path, text));
        id
    }

    pub fn len(&self) -> usize {
        self.files.len()
    }

    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    pub fn file(&self, id: FileId) -> Option<&SourceFile> {
        self.files.get(id.0 as usize)
    }

    /// Path of a file (empty path for an unknown id).
    pub fn path(&self, id: FileId) -> &Path {
        self.file(id).map_or(Path::new(""), |f| f.path.as_path())
    }

    /// Text of a file (empty for an unknown id).
    pub fn text(&self, id: FileId) -> &str {
        self.file(id).map_or("", |f| f.text.as_str())
    }

    /// The source text covered by a span ("" if out of range).
    pub fn snippet(&self, span: Span) -> &str {
        self.text(span.file)
            .get(span.start as usize..span.end as usize)
            .unwrap_or("")
    }

    /// Path, 1-based line and 1-based column of the start of `span`.
    pub fn line_col(&self, span: Span) -> (&Path, u32, u32) {
        match self.file(span.file) {
            Some(f) => {
                let (l, c) = f.line_col(span.start as usize);
                (f.path.as_path(), l, c)
            }
            None => (Path::new("<unknown>"), 0, 0),
        }
    }

    /// The first source line of `span` with a caret underline below the spanned part, in the style of
    /// rustc. A span that runs past the end of its first line is underlined to the end of that line.
    pub fn excerpt(&self, span: Span) -> String {
        let Some(f) = self.file(span.file) else {
            return String::new();
        };
        let start = f.floor_boundary(span.start as usize);
        let end = f.floor_boundary(span.end as usize).max(start);
        let line = f.line_index(start);
        let text = f.line_text(line);
        let line_start = f.line_starts[line];
        let line_end = line_start + text.len();
        let col0 = f
            .text
            .get(line_start..start)
            .map_or(0, |s| s.chars().count());
        let under_end = end.min(line_end).max(start);
        let width = f
            .text
            .get(start..under_end)
            .map_or(0, |s| s.chars().count())
            .max(1);
        let num = (line + 1).to_string();
        let pad = " ".repeat(num.len());
        // Tabs are kept in the quoted line; mirror them in the underline prefix so carets line up.
        let prefix: String = text
            .chars()
            .take(col0)
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        format!(
            "{pad} |\n{num} | {text}\n{pad} | {prefix}{}",
            "^".repeat(width)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_and_offset_roundtrip() {
        let mut m = SourceMap::new();
        let id = m.add("a.xml".into(), "ab\ncdé\r\nxyz".into());
        let f = m.file(id).unwrap();
        assert_eq!(f.line_col(0), (1, 1));
        assert_eq!(f.line_col(3), (2, 1));
        // 'é' is two bytes: the 'x' on line 3 is at byte 9.
        assert_eq!(f.line_col(9), (3, 1));
        assert_eq!(f.offset_of(3, 2), 10);
        assert_eq!(f.offset_of(2, 3), 5);
        let span = Span::new(id, 4..7);
        assert_eq!(m.snippet(span), "dé");
        assert_eq!(m.excerpt(span), "  |\n2 | cdé\n  |  ^^");
    }
}

//! Diagnostics: errors and warnings with an optional source span, rendered like rustc.
//!
//! Rendering format (the first line is what tools and tests match on):
//! ```text
//! path/scene.xml:12:27: error: could not parse float value "abc"
//!    |
//! 12 |     <float name="x" value="abc"/>
//!    |                            ^^^
//!    = note: ...
//! ```

use crate::source::{SourceMap, Span};
use std::fmt::Write as _;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    Error,
    Warning,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub message: String,
    pub span: Option<Span>,
    pub notes: Vec<String>,
}

impl Diagnostic {
    pub fn error(message: impl Into<String>, span: Option<Span>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            message: message.into(),
            span,
            notes: Vec::new(),
        }
    }

    pub fn warning(message: impl Into<String>, span: Option<Span>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            message: message.into(),
            span,
            notes: Vec::new(),
        }
    }

    pub fn with_note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }

    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// `path:line:col` of the span start, or `None` without a span.
    pub fn location(&self, sources: &SourceMap) -> Option<String> {
        self.span.map(|s| {
            let (p, l, c) = sources.line_col(s);
            format!("{}:{l}:{c}", p.display())
        })
    }

    /// Renders the diagnostic: a header line `path:line:col: error: message`, the quoted source line
    /// with a caret underline, then one `= note:` line per note.
    pub fn render(&self, sources: &SourceMap) -> String {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        let mut out = String::new();
        match self.location(sources) {
            Some(loc) => {
                let _ = write!(out, "{loc}: {sev}: {}", self.message);
            }
            None => {
                let _ = write!(out, "{sev}: {}", self.message);
            }
        }
        if let Some(span) = self.span {
            let ex = sources.excerpt(span);
            if !ex.is_empty() {
                out.push('\n');
                out.push_str(&ex);
            }
        }
        for n in &self.notes {
            let _ = write!(out, "\n  = note: {n}");
        }
        out
    }
}

/// Renders a list of diagnostics separated by blank lines.
pub fn render_all(diags: &[Diagnostic], sources: &SourceMap) -> String {
    diags
        .iter()
        .map(|d| d.render(sources))
        .collect::<Vec<_>>()
        .join("\n\n")
}

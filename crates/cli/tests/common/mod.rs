//! Helpers shared by the command-line test binaries: the binary under test, scratch directories,
//! a small valid scene around a body, and one run of `bslc` with its exit code and output. (One
//! copy for every test file of the crate; each binary uses only some of them.)
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `bslc` binary built for these tests.
pub fn bslc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bslc"))
}

/// A fresh scratch directory for one test, named after the test binary, the process and `name`
/// (so test binaries and concurrent runs never share one).
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "bslc-{}-{}-{name}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An 8-pixel-high perspective sensor whose width is the scene parameter `$w`.
pub const SENSOR: &str = r#"<sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,4" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="$w"/><integer name="height" value="8"/></film></sensor>"#;

/// A valid scene around `body` (line 6 holds `body`'s first line); `$w` defaults to 8.
pub fn scene(body: &str) -> String {
    format!("<scene version=\"3.0.0\">\n<default name=\"w\" value=\"8\"/>\n{SENSOR}\n{body}\n</scene>\n")
}

/// One finished run of the binary.
pub struct Run {
    /// The exit code (-1 when killed by a signal).
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    /// Asserts the exit code and that `stream` (the run's stdout or stderr) contains `needle`;
    /// the message shows stderr (and the stream searched).
    pub fn expect(&self, code: i32, stream: &str, needle: &str) {
        assert_eq!(self.code, code, "{}", self.stderr);
        assert!(stream.contains(needle), "no '{needle}' in:\n{stream}");
    }
}

/// Runs `bslc args…` in `dir`.
pub fn run(dir: &Path, args: &[&str]) -> Run {
    let out = bslc().current_dir(dir).args(args).output().unwrap();
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

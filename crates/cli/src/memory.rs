//! The command line's side of the memory check: `--max-memory` sizes, the default limit (what
//! the machine or the cgroup has available), measured resident memory (Linux `/proc`), and the
//! refusal message with the estimate's main terms and an option that would fit.

use bslc_core::memory::MemoryEstimate;

/// Parses `123`, `512K`, `1.5G`, `2GiB`, `800MB` (K/M/G/T are powers of 1024).
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num
        .parse()
        .map_err(|_| format!("expected a size such as 8G or 512M, got '{s}'"))?;
    let scale: f64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" | "kib" => 1024.0,
        "m" | "mb" | "mib" => 1024.0 * 1024.0,
        "g" | "gb" | "gib" => 1024.0 * 1024.0 * 1024.0,
        "t" | "tb" | "tib" => 1024.0 * 1024.0 * 1024.0 * 1024.0,
        _ => return Err(format!("unknown size unit in '{s}' (use K, M, G or T)")),
    };
    let bytes = value * scale;
    if !(1.0..1.8e19).contains(&bytes) {
        return Err(format!("size out of range: '{s}'"));
    }
    Ok(bytes as u64)
}

/// `1.23 GiB` style.
pub fn show(bytes: u64) -> String {
    let b = bytes as f64;
    let k = 1024.0;
    if b >= k * k * k {
        format!("{:.2} GiB", b / (k * k * k))
    } else if b >= k * k {
        format!("{:.1} MiB", b / (k * k))
    } else if b >= k {
        format!("{:.1} KiB", b / k)
    } else {
        format!("{bytes} B")
    }
}

fn proc_status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    let kib: u64 = line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kib * 1024)
}

/// Peak resident memory of this process so far (Linux; None elsewhere).
pub fn peak_rss() -> Option<u64> {
    proc_status_kib("VmHWM:")
}

/// Resident memory of this process now (Linux; None elsewhere).
pub fn current_rss() -> Option<u64> {
    proc_status_kib("VmRSS:")
}

/// Memory available to this process: the machine's `MemAvailable`, or less when a cgroup
/// (v2 `memory.max`, v1 `memory.limit_in_bytes`) limits it.
pub fn available() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let avail = meminfo
        .lines()
        .find(|l| l.starts_with("MemAvailable:"))
        .and_then(|l| {
            l["MemAvailable:".len()..]
                .trim()
                .trim_end_matches("kB")
                .trim()
                .parse::<u64>()
                .ok()
        })?
        * 1024;
    let read = |p: &str| -> Option<u64> { std::fs::read_to_string(p).ok()?.trim().parse().ok() };
    let cgroup = read("/sys/fs/cgroup/memory.max")
        .map(|max| max.saturating_sub(read("/sys/fs/cgroup/memory.current").unwrap_or(0)))
        .or_else(|| {
            read("/sys/fs/cgroup/memory/memory.limit_in_bytes").map(|max| {
                max.saturating_sub(read("/sys/fs/cgroup/memory/memory.usage_in_bytes").unwrap_or(0))
            })
        });
    Some(match cgroup {
        // A v1 "unlimited" limit is a huge number: min() keeps the machine's figure.
        Some(c) => avail.min(c + current_rss().unwrap_or(0)),
        None => avail,
    })
}

/// The default `--max-memory`: 90 % of [`available`] (None when it cannot be read).
pub fn default_limit() -> Option<u64> {
    available().map(|a| a / 10 * 9)
}

/// The refusal message's body: the main terms and what would fit.
pub fn report(
    e: &MemoryEstimate,
    limit: u64,
    res: (u32, u32),
    lvc_defaults_to_pixels: bool,
) -> String {
    let mut out = String::from("  main terms of the estimate:\n");
    for (what, bytes) in e.sorted().iter().take(6) {
        out.push_str(&format!("    {:>11}  {what}\n", show(*bytes)));
    }
    let mut hints = Vec::new();
    // 5 % margin: the measured parts of the estimate (the program) vary a little between runs.
    if let Some(n) = e.light_paths_that_fit(limit / 20 * 19) {
        hints.push(format!(
            "fewer light paths per pass: --light-paths {n} (now {}) fits",
            e.light_paths
        ));
    }
    if let Some(f) = e.pixel_fraction_that_fits(limit / 20 * 19, lvc_defaults_to_pixels) {
        let s = f.sqrt();
        let (w, h) = (
            ((res.0 as f64 * s) as u32).max(1),
            ((res.1 as f64 * s) as u32).max(1),
        );
        if (w, h) != res {
            hints.push(format!("a smaller image: --res {w}x{h} fits"));
        }
    }
    if hints.is_empty() {
        out.push_str(
            "  no smaller setting of this render fits; raise --max-memory if the memory is there",
        );
    } else {
        out.push_str(&format!(
            "  options that fit: {} (or raise --max-memory)",
            hints.join("; ")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_units() {
        assert_eq!(parse_size("123").unwrap(), 123);
        assert_eq!(parse_size("2K").unwrap(), 2048);
        assert_eq!(parse_size("1.5G").unwrap(), 1_610_612_736);
        assert_eq!(parse_size("512MiB").unwrap(), 512 << 20);
        for bad in ["", "G", "-1G", "1X", "1e3", "nanG", "0"] {
            assert!(parse_size(bad).is_err(), "{bad} accepted");
        }
    }
}

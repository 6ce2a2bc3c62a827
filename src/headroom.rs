//! How much more memory this process may take, so that a drawing too large
//! to read is refused in one line before it is decoded: a failed
//! allocation aborts the process (a 20,000 × 20,000 px drawing under a
//! 1 GB address-space limit ended in SIGABRT), and the OOM killer ends it
//! without a word.
//!
//! The least of three limits, each where it can be read: the address-space
//! limit (`ulimit -v`) less the address space in use, the memory the
//! kernel says is available (`MemAvailable` and free swap), and a
//! container's memory limit (cgroup v2 `memory.max` less
//! `memory.current`). None where none can be read: nothing is refused.

use std::path::Path;

/// Bytes this process may still allocate, if any limit is known.
pub fn bytes() -> Option<u64> {
    [address_space(), available(), cgroup()]
        .into_iter()
        .flatten()
        .min()
}

#[cfg(target_os = "linux")]
fn address_space() -> Option<u64> {
    use nix::sys::resource::{getrlimit, Resource};
    let (soft, _) = getrlimit(Resource::RLIMIT_AS).ok()?;
    if soft == nix::sys::resource::RLIM_INFINITY {
        return None;
    }
    // statm's first field: the address space in use, in pages.
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().next()?.parse().ok()?;
    Some(soft.saturating_sub(pages.saturating_mul(4096)))
}

#[cfg(not(target_os = "linux"))]
fn address_space() -> Option<u64> {
    None
}

/// `MemAvailable` plus `SwapFree` from `/proc/meminfo`.
fn available() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib = |key: &str| -> Option<u64> {
        let line = info.lines().find(|l| l.starts_with(key))?;
        line[key.len()..].split_whitespace().next()?.parse().ok()
    };
    let total = kib("MemAvailable:")? + kib("SwapFree:").unwrap_or(0);
    Some(total.saturating_mul(1024))
}

/// The cgroup v2 limit of this process's group, less what it uses.
fn cgroup() -> Option<u64> {
    let own = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    // v2 has one line, "0::/path".
    let rel = own.lines().find_map(|l| l.strip_prefix("0::"))?;
    let dir = Path::new("/sys/fs/cgroup").join(rel.trim_start_matches('/'));
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).ok();
    let max: u64 = read("memory.max")?.trim().parse().ok()?; // "max": no limit
    let current: u64 = read("memory.current")?.trim().parse().ok()?;
    Some(max.saturating_sub(current))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On Linux the kernel's figure is always there, and no limit exceeds
    /// the memory and swap the machine reports.
    #[cfg(target_os = "linux")]
    #[test]
    fn the_headroom_is_known_and_at_most_what_is_available() {
        let avail = available().expect("/proc/meminfo has MemAvailable");
        assert!(avail > 0);
        let all = bytes().expect("a headroom");
        assert!(all <= avail && all > 0, "{all} of {avail}");
    }
}

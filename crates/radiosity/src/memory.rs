//! What the machine can give: the memory available now, for checks made before a large
//! allocation (a mesh, a full form-factor matrix) so that a request the machine cannot meet is
//! refused with a message instead of an abort. Allocations themselves are fallible too
//! (`try_reserve`), since other processes may take the memory in between.

/// Bytes of memory available to a new allocation without swapping: `MemAvailable` of
/// `/proc/meminfo` (Linux 3.14 and later). `None` where the platform does not say.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    parse_mem_available(&text)
}

/// The `MemAvailable:   123456 kB` line of a `/proc/meminfo` text, in bytes.
pub fn parse_mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line["MemAvailable:".len()..].split_whitespace();
    let value: u64 = words.next()?.parse().ok()?;
    let scale = match words.next() {
        Some("kB") => 1024,
        None => 1,
        Some(_) => return None,
    };
    value.checked_mul(scale)
}

/// `bytes` in GiB, for messages.
pub fn gib(bytes: u64) -> f64 {
    bytes as f64 / (1u64 << 30) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_mem_available_in_bytes() {
        let text = "MemTotal:       32768000 kB\nMemFree:  100 kB\nMemAvailable:   23058724 kB\n";
        // 23058724 KiB × 1024 B/KiB.
        assert_eq!(parse_mem_available(text), Some(23_058_724 * 1024));
        assert_eq!(parse_mem_available("MemTotal: 1 kB\n"), None);
        assert_eq!(parse_mem_available("MemAvailable: lots kB\n"), None);
    }
}

//! A one-line description of the machine, for benchmark reports (the brief asks every
//! measurement to name its machine).

/// "CPU model, N logical cores, M GiB memory" from /proc (Linux); the core count alone
/// elsewhere.
pub fn describe() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let mem = std::fs::read_to_string("/proc/meminfo").ok().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("MemTotal:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
    });
    match mem {
        Some(kb) => format!(
            "{cpu}, {cores} logical cores, {:.0} GiB memory",
            kb / (1024.0 * 1024.0)
        ),
        None => format!("{cpu}, {cores} logical cores"),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn names_the_core_count() {
        let d = super::describe();
        let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
        assert!(d.contains(&format!("{cores} logical cores")), "{d}");
    }
}

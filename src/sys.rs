//! The machine and the process, as Linux reports them in `/proc`, and the one
//! 64-bit FNV-1a hash of the crate. Every reader returns `None` where the file
//! or field is missing (another system): the callers then skip what needs it.

/// The first number of the line of `/proc/<file>` that starts with `field`
/// (e.g. `VmHWM:` of `self/status`, in kB), or of its first line if
/// `field` is empty.
fn proc_number(file: &str, field: &str) -> Option<f64> {
    let text = std::fs::read_to_string(format!("/proc/{file}")).ok()?;
    let line = if field.is_empty() {
        text.lines().next()?
    } else {
        text.lines().find(|l| l.starts_with(field))?
    };
    let mut words = line.split_whitespace();
    if !field.is_empty() {
        words.next();
    }
    words.next()?.parse().ok()
}

/// A rayon pool of `threads` threads (0: rayon's default), for the run, the
/// benchmarks and the examples.
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, rayon::ThreadPoolBuildError> {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build()
}

/// The memory the machine can give a new process: `MemAvailable` of
/// `/proc/meminfo` (or `MemTotal` if the kernel gives no estimate), in bytes.
pub fn available_memory() -> Option<u64> {
    let kb =
        proc_number("meminfo", "MemAvailable:").or_else(|| proc_number("meminfo", "MemTotal:"))?;
    Some(kb as u64 * 1024)
}

/// The process's peak resident set size (`VmHWM` of `/proc/self/status`), bytes.
pub fn peak_rss_bytes() -> Option<u64> {
    Some(proc_number("self/status", "VmHWM:")? as u64 * 1024)
}

/// CPU time of the calling thread (seconds): `clock_gettime` of
/// `CLOCK_THREAD_CPUTIME_ID`, exact to the nanosecond (the scheduler's
/// `/proc/thread-self/schedstat` of a running thread moves only at its ticks).
pub fn thread_cpu_seconds() -> Option<f64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec it is handed.
    #[allow(unsafe_code)]
    let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (r == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}

/// User + system CPU seconds of this process (all its threads) so far, from
/// `/proc/self/stat` (fields 14 and 15, in clock ticks of the kernel's fixed
/// user-space rate, `USER_HZ` = 100); `None` where there is no such file.
pub fn process_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    parse_proc_stat_cpu(&text)
}

/// User + system seconds from the text of a `/proc/PID/stat` file.
pub fn parse_proc_stat_cpu(text: &str) -> Option<f64> {
    // The command name (field 2) is in parentheses and may hold spaces.
    let rest = &text[text.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = f.get(11)?.parse().ok()?;
    let stime: u64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) as f64 / 100.0)
}

/// The 1-minute load average, from `/proc/loadavg`.
pub fn load_average() -> Option<f64> {
    proc_number("loadavg", "")
}

/// 64-bit FNV-1a hash of `bytes` (checkpoint checksums, sweep seeds).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    #[test]
    fn cpu_seconds_from_proc_stat() {
        let line =
            "4242 (a (b) c) R 1 4242 4242 0 -1 4194304 100 0 0 0 1234 56 0 0 20 0 1 0 99 1000 50";
        assert_eq!(super::parse_proc_stat_cpu(line), Some(12.90));
        assert_eq!(super::parse_proc_stat_cpu("garbage"), None);
    }

    use super::*;

    #[test]
    fn fnv1a_matches_the_reference_values() {
        // The FNV-1a test vectors of the reference implementation.
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn proc_readers_read_this_machine() {
        if std::path::Path::new("/proc/self/status").exists() {
            assert!(peak_rss_bytes().is_some_and(|b| b > 0));
            assert!(available_memory().is_some_and(|b| b > 0));
            assert!(thread_cpu_seconds().is_some_and(|s| s >= 0.0));
            assert!(load_average().is_some_and(|l| l >= 0.0));
        }
    }

    /// The thread clock resolves a millisecond of work (the tick-driven
    /// schedstat did not) and never runs ahead of the wall clock.
    #[test]
    fn the_thread_clock_resolves_a_millisecond_of_work() {
        let (c0, w0) = (thread_cpu_seconds().unwrap(), std::time::Instant::now());
        let mut x = 1.0f64;
        while w0.elapsed() < std::time::Duration::from_millis(2) {
            x = std::hint::black_box(x * 1.000_000_1);
        }
        let (dc, dw) = (
            thread_cpu_seconds().unwrap() - c0,
            w0.elapsed().as_secs_f64(),
        );
        assert!(dc > 0.0 && dc <= dw + 1e-4, "cpu {dc} s, wall {dw} s");
    }
}

//! The process's CPU time, for the cost columns of the bench report.

/// CPU time this process has used so far, user and system, every thread together, in seconds;
/// `None` where the platform does not say.
#[cfg(unix)]
pub fn process_cpu_s() -> Option<f64> {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes one `rusage` through the pointer, which points at one.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) };
    if rc != 0 {
        return None;
    }
    // SAFETY: the call succeeded, so it filled the struct (all-zero is a valid one anyway).
    let usage = unsafe { usage.assume_init() };
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(seconds(usage.ru_utime) + seconds(usage.ru_stime))
}

/// CPU time this process has used so far; `None`: this platform does not say.
#[cfg(not(unix))]
pub fn process_cpu_s() -> Option<f64> {
    None
}

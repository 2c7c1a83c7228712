//! The process-wide malloc setting of every process that moves frames.

/// Makes glibc's malloc keep freed memory in the process. A process that moves frames
/// allocates and frees buffers of 0.3 to 1 MB all the time (a dozen a panorama, on every
/// conversion to and from the wire), and by default glibc gives each a fresh mmap whose pages
/// fault in zeroed, which costs more than the copies themselves (`tpmddn bench` is about 12%
/// faster in process and 20% faster over gRPC with this). Call it first thing in `main` (the
/// `tpmddn` binary does, and so does the wire benchmark); it does nothing on other platforms.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn keep_freed_memory() {
    // SAFETY: mallopt only sets malloc parameters (glibc takes its own lock to do so); it
    // has no memory-safety precondition.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

/// Makes glibc's malloc keep freed memory in the process; nothing on this platform.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn keep_freed_memory() {}

//! The `gearfault` command: a thin shell over the library (see `cli`).

fn main() -> std::process::ExitCode {
    keep_freed_memory();
    gearfault::cli::main()
}

/// Largest block glibc may serve from the heap instead of its own `mmap`
/// (the ceiling glibc accepts on 64-bit targets, `HEAP_MAX_SIZE / 2`), B.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const MMAP_THRESHOLD_BYTES: libc::c_int = 32 << 20;
/// Free memory at the heap's top that glibc keeps instead of returning it
/// to the kernel, B.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const TRIM_THRESHOLD_BYTES: libc::c_int = 1 << 30;

/// A diagnosis allocates and frees the same large buffers (a recording's
/// channels, transforms, order spectra) stage after stage. By default
/// glibc maps each block over 128 KiB afresh and returns it on free, so
/// every stage faults its pages in again and the kernel zeroes them: on
/// the shipped 50 s recording page faults were ~6 % of the process
/// (`perf record`) and keeping freed memory took ~1.3 ms off its ~30 ms
/// (docs/decision-rule.md section 6, "Whole process, seventh session").
/// The command is short-lived, so the memory it keeps is released at exit;
/// the library and the Python module leave the allocator alone.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; called before any
    // other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES);
        libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES);
    }
}

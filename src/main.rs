//! The `gearfault` command: a thin shell over the library (see `cli`).

fn main() -> std::process::ExitCode {
    allocator::tune();
    gearfault::cli::main()
}

/// The command's memory: glibc's allocator tuned for a short-lived process
/// that allocates and frees the same large buffers stage after stage (a
/// recording's channels, transforms, order spectra), on several threads.
///
/// Only the binary does this; the library and the Python module leave the
/// allocator alone. Every step is a hint: where it does not apply (another
/// libc, transparent huge pages off, a glibc whose heaps differ) the
/// allocator behaves as by default and only the speed differs.
///
/// Measured (docs/decision-rule.md section 6, "Whole process, ninth
/// session"): on the shipped 50 s recording, `diagnose --no-model` faulted
/// 3,149 pages (12 MB touched afresh, each page zeroed by the kernel) and
/// spent ~10 % of its CPU in the kernel's fault path; with huge pages
/// under the heaps 842 faults, 30.6 -> 26.8 ms wall, and the model-
/// validated diagnosis 420 -> 394 ms.
mod allocator {
    /// Largest block glibc may serve from the heap instead of its own
    /// `mmap` (the ceiling glibc accepts on 64-bit targets,
    /// `HEAP_MAX_SIZE / 2`), B.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    const MMAP_THRESHOLD_BYTES: libc::c_int = 32 << 20;
    /// Free memory at the heap's top that glibc keeps instead of returning
    /// it to the kernel, B.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    const TRIM_THRESHOLD_BYTES: libc::c_int = 1 << 30;
    /// Size of one of glibc's per-thread heaps on 64-bit targets, and their
    /// alignment, B: `HEAP_MAX_SIZE = 2 * DEFAULT_MMAP_THRESHOLD_MAX`
    /// = 2 * 4 MiB * sizeof(long) (glibc `malloc/arena.c`; glibc 2.36
    /// here). Should a glibc differ, the hint lands on part of a heap, or
    /// on none, and only the speed differs.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    const THREAD_HEAP_BYTES: usize = 64 << 20;
    /// Extra memory glibc asks the kernel for whenever a heap grows
    /// (`M_TOP_PAD`), B: one thread heap's worth. The main heap then grows
    /// in steps large enough to hold huge pages, and a thread's heap is
    /// made read-write whole when it is created (`new_heap` adds the pad up
    /// to `HEAP_MAX_SIZE`), so no protection boundary splits a huge page.
    /// Address space only: untouched pages cost nothing.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    const TOP_PAD_BYTES: libc::c_int = THREAD_HEAP_BYTES as libc::c_int;
    /// A block larger than what the heap holds at start-up, allocated and
    /// freed once so that the main heap grows by [`TOP_PAD_BYTES`] now,
    /// before it is marked for huge pages, B.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    const MAIN_HEAP_PRIME_BYTES: usize = 1 << 20;
    /// A block size served by the calling thread's own heap, B: above
    /// glibc's per-thread cache (`tcache`, blocks up to 1,032 B), which can
    /// hold blocks of other heaps freed by this thread (rayon's start-up
    /// frees what the spawning thread allocated).
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    const THREAD_HEAP_PROBE_BYTES: usize = 4096;
    /// The kernel's transparent huge page size (absent when the kernel has
    /// none).
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    const HUGE_PAGE_SIZE_FILE: &str = "/sys/kernel/mm/transparent_hugepage/hpage_pmd_size";

    /// Sets the allocator up; call first in `main`, before any thread.
    ///
    /// 1. Freed memory is kept: by default glibc maps each block over
    ///    128 KiB afresh and returns it on free, so every stage faulted its
    ///    pages in again (seventh session: ~1.3 ms of ~30).
    /// 2. The heaps sit on transparent huge pages (`MADV_HUGEPAGE`; the
    ///    machine's default is often `madvise`): one fault and one 2 MiB
    ///    clear instead of 512 faults. glibc does this itself under the
    ///    `glibc.malloc.hugetlb=1` tunable, which only the environment of
    ///    the process can set; this is the same hint, given from inside.
    ///    The main heap is marked here; each of rayon's worker threads
    ///    marks its own heap as it starts ([`mark_thread_heap`]).
    pub fn tune() {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        {
            // Read first: its buffer must not take the padded growth that
            // `mark_main_heap` is to mark.
            let huge_page_bytes = transparent_huge_page_bytes();
            // SAFETY: mallopt only sets allocator parameters; called
            // before any other thread exists.
            unsafe {
                libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES);
                libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES);
                libc::mallopt(libc::M_TOP_PAD, TOP_PAD_BYTES);
            }
            let Some(huge_page_bytes) = huge_page_bytes else {
                return;
            };
            mark_main_heap(huge_page_bytes);
            // The global pool, as rayon would build it (RAYON_NUM_THREADS
            // is still honoured), with the hint in each worker. An error
            // means a pool exists already: nothing to mark then.
            let _ = rayon::ThreadPoolBuilder::new()
                .start_handler(move |_| mark_thread_heap(huge_page_bytes))
                .build_global();
        }
    }

    /// The transparent huge page size, B, when the kernel has them.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn transparent_huge_page_bytes() -> Option<usize> {
        let text = std::fs::read_to_string(HUGE_PAGE_SIZE_FILE).ok()?;
        let bytes: usize = text.trim().parse().ok()?;
        bytes.is_power_of_two().then_some(bytes)
    }

    /// Grows the main heap by [`TOP_PAD_BYTES`] and marks the whole huge
    /// pages of the new part.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn mark_main_heap(huge_page_bytes: usize) {
        // SAFETY: sbrk(0) only reads the break; the block is freed at
        // once; madvise is given whole pages of the heap's own mapping.
        unsafe {
            let before = libc::sbrk(0) as usize;
            // black_box: a malloc freed unused would be removed.
            let block = std::hint::black_box(libc::malloc(MAIN_HEAP_PRIME_BYTES));
            libc::free(block);
            let after = libc::sbrk(0) as usize;
            let lo = (before + huge_page_bytes - 1) & !(huge_page_bytes - 1);
            let hi = after & !(huge_page_bytes - 1);
            if hi > lo {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
            }
        }
    }

    /// Marks the calling thread's glibc heap (the aligned
    /// [`THREAD_HEAP_BYTES`] region that holds its blocks), when the
    /// thread has one (its blocks lie above the main heap's break; a thread
    /// sharing the main heap has nothing more to mark).
    ///
    /// The rest of the heap's first huge page is then taken by one block
    /// that is never freed: rayon's start-up has touched that page's start
    /// in small pages, and the kernel backs a region by a huge page only
    /// while none of its small pages is mapped, so without the filler the
    /// thread's next 2 MiB of blocks would fault page by page (measured:
    /// 1,646 -> 620 faults, 28.5 -> 27.2 ms). Address space only: the
    /// filler's pages are never touched.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn mark_thread_heap(huge_page_bytes: usize) {
        // SAFETY: the probe is freed at once and the filler kept for the
        // life of the process; sbrk(0) only reads the break; madvise only
        // sets a hint on the mapping (a range outside any mapping fails
        // with ENOMEM and changes nothing).
        unsafe {
            let probe = std::hint::black_box(libc::malloc(THREAD_HEAP_PROBE_BYTES));
            let address = probe as usize;
            libc::free(probe);
            let heap = address & !(THREAD_HEAP_BYTES - 1);
            if probe.is_null() || heap <= libc::sbrk(0) as usize {
                return;
            }
            libc::madvise(
                heap as *mut libc::c_void,
                THREAD_HEAP_BYTES,
                libc::MADV_HUGEPAGE,
            );
            let first_huge_page_end = heap + huge_page_bytes;
            if first_huge_page_end > address + THREAD_HEAP_PROBE_BYTES {
                let filler = libc::malloc(first_huge_page_end - address);
                std::hint::black_box(filler);
            }
        }
    }
}

//! `kinecal`: the thin command-line front of the library (see [`cli`]).

mod cli;

fn main() -> std::process::ExitCode {
    keep_freed_memory();
    cli::main()
}

/// glibc's allocator returns freed memory at the top of a heap to the
/// system once it exceeds a threshold (128 KiB, raised as large blocks are
/// freed), and each thread's heap grows and shrinks by `mprotect`: a
/// calibration that allocates and frees matrices of a few MB stage after
/// stage then faults the same pages in again and again (8,000 page faults
/// and about a fifth of the experiment's CPU in the kernel). A command-line
/// run is short and its peak is what it needs, so the freed memory is kept
/// for reuse: no trimming and no separate mappings below 256 MiB. Other
/// allocators and platforms are left as they are.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // glibc's `mallopt` parameters (malloc.h)
        const M_TRIM_THRESHOLD: std::ffi::c_int = -1;
        const M_MMAP_THRESHOLD: std::ffi::c_int = -3;
        const KEEP: std::ffi::c_int = 256 << 20;
        extern "C" {
            fn mallopt(param: std::ffi::c_int, value: std::ffi::c_int) -> std::ffi::c_int;
        }
        // SAFETY: `mallopt` only sets the allocator's tuning parameters; it is
        // called before any thread starts. A refused value (0 returned)
        // leaves glibc's defaults, which are correct, only slower.
        unsafe {
            mallopt(M_TRIM_THRESHOLD, KEEP);
            mallopt(M_MMAP_THRESHOLD, KEEP);
        }
    }
}

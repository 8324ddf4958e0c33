//! `kinecal`: the thin command-line front of the library (see [`cli`]).

mod cli;

/// The binary's allocator is mimalloc (its version 2, the crate's `v2`
/// feature), not the system's. A calibration allocates and frees stacked
/// matrices of a few MB stage after stage, from two threads: glibc's
/// allocator keeps a heap per thread, grows and shrinks it page by page
/// (about 5,800 page faults per default experiment, each a few µs in a
/// virtual machine, about a tenth of its CPU in the kernel), while mimalloc
/// reuses freed blocks across threads and maps its memory in 2 MB pages
/// (about 230 page faults in all). Measured on the 2-core VM, the builds
/// alternated: against glibc, `kinecal experiment` 5–10 % less CPU and a
/// 10^6-pose `compensate` 5.5 against 6.1 s. Against mimalloc 3 (the
/// crate's default) version 2 touches half the memory: a peak RSS of 52
/// against 91 MB in the experiment, with half the kernel time (12 against
/// 25–29 ms, zeroing the pages) and 6 % less CPU in all (medians of 25
/// alternated runs, twice); `--monte-carlo 100` 3.8–4.0 against 4.1–4.3 s;
/// a 10^6-pose `compensate` 5.25 against 5.8 s in 29 against 31 MB (bounded
/// either way). The library allocates through whatever allocator its user
/// chooses.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cli::main()
}

//! `kinecal`: the thin command-line front of the library (see [`cli`]).

mod cli;

/// The binary's allocator is mimalloc, not the system's. A calibration
/// allocates and frees stacked matrices of a few MB stage after stage, from
/// two threads: glibc's allocator keeps a heap per thread, grows and shrinks
/// it page by page (about 5,800 page faults per default experiment, each a
/// few µs in a virtual machine, about a tenth of its CPU in the kernel),
/// while mimalloc reuses freed blocks across threads and its arenas, 64 MB
/// aligned, are mapped in 2 MB pages (38 of them; 270 page faults in all,
/// a peak RSS of 85 against 28 MB). Measured on the 2-core VM, the two builds
/// alternated: `kinecal experiment` 5–10 % less CPU (15 runs each: minimum
/// 174 against 194 ms, median 223 against 234 ms), a 10^6-pose `compensate`
/// 5.5 against 6.1 s with a peak RSS of 31 against 17 MB (bounded either
/// way). The library allocates through whatever allocator its user chooses.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cli::main()
}

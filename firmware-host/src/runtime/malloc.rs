//! glibc's allocator keeps an arena per thread that allocates (up to 8 per core), and memory freed in
//! one is reused only by the threads that land on it: with tokio's workers, rayon's pool and the
//! networks' threads, resident memory climbs for many minutes before it levels off. Measured with
//! `invigorate soak` (BENCHMARKS.md, "Soak"): two arenas cut the growth about fivefold.

/// Caps glibc's arenas at `ARENAS` before any thread starts, unless the environment already set
/// MALLOC_ARENA_MAX (then glibc's reading of it stands). Elsewhere (musl, other systems) a no-op.
pub fn limit_arenas() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("MALLOC_ARENA_MAX").is_none() {
        const ARENAS: libc::c_int = 2;
        // SAFETY: mallopt only sets an allocator parameter; called on the main thread before any
        // other thread exists.
        let ok = unsafe { libc::mallopt(libc::M_ARENA_MAX, ARENAS) };
        if ok != 1 {
            eprintln!(
                "warning: mallopt(M_ARENA_MAX, {ARENAS}) refused; memory may grow for longer"
            );
        }
    }
}

//! Coverage counters for the fuzz harnesses of `tests/it/fuzz`. Only the instrumented
//! build of `scripts/fuzz` has them: it compiles this crate (and nothing else) with
//! SanitizerCoverage's inline 8-bit counters and `--cfg lapmcap_fuzz`, so each module's
//! counters are registered here by `__sanitizer_cov_8bit_counters_init`. In an ordinary
//! build [`counter_regions`] is empty and nothing here runs.

/// The counter regions `(address, length)` of the instrumented modules (empty in an
/// ordinary build).
pub fn counter_regions() -> Vec<(usize, usize)> {
    #[cfg(lapmcap_fuzz)]
    {
        instrumented::REGIONS
            .lock()
            .map(|r| r.clone())
            .unwrap_or_default()
    }
    #[cfg(not(lapmcap_fuzz))]
    {
        Vec::new()
    }
}

#[cfg(lapmcap_fuzz)]
mod instrumented {
    use std::sync::Mutex;

    pub(super) static REGIONS: Mutex<Vec<(usize, usize)>> = Mutex::new(Vec::new());

    /// Called by SanitizerCoverage's module constructors with each module's counters.
    ///
    /// # Safety
    /// Called by the instrumentation with a `[start, stop)` range of counters that lives
    /// for the whole process.
    #[no_mangle]
    pub unsafe extern "C" fn __sanitizer_cov_8bit_counters_init(start: *mut u8, stop: *mut u8) {
        if let Ok(mut r) = REGIONS.lock() {
            if !start.is_null() && stop > start {
                r.push((start as usize, stop as usize - start as usize));
            }
        }
    }
}

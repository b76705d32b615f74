//! The tests that read `../shared`, one per shared data set, so a newcomer's run without
//! it skips three tests and says which: the MCAP conformance files, the real circuits
//! (racing lines of Silverstone, Spa, … for curvature, the cvxpy reference, the
//! forward–backward profile, the duals and the infeasibility diagnosis), and the real
//! logger files of `../shared/data/real`. Each check is a function of its area's module,
//! called here with the shared folder; the test fails on the first check that fails,
//! naming it. Under `LAPMCAP_REQUIRE_SHARED=1` (CI) a missing `../shared` fails them.

use std::path::Path;

use crate::common;

/// A check of one area on the shared folder, by name.
type Check = (&'static str, fn(&Path));

/// Runs each named check, all of them, and fails listing those that failed.
fn run_all(test: &str, checks: &[Check]) {
    let Some(shared) = common::shared(test) else {
        return;
    };
    let mut failed = Vec::new();
    for (name, check) in checks {
        let r = std::panic::catch_unwind(|| check(&shared));
        match r {
            Ok(()) => println!("{test}: {name} ok"),
            Err(_) => failed.push(*name),
        }
    }
    assert!(failed.is_empty(), "{test}: failed: {failed:?}");
}

#[test]
fn shared_mcap_conformance_files() {
    run_all(
        "shared_mcap_conformance_files",
        &[
            (
                "decode_robust::conformance_files_scan_with_decoders",
                crate::decode_robust::conformance_files_scan_with_decoders,
            ),
            (
                "foundation::conformance_files_read_without_panic",
                crate::foundation::conformance_files_read_without_panic,
            ),
        ],
    );
}

#[test]
fn shared_real_circuits() {
    run_all(
        "shared_real_circuits",
        &[
            (
                "foundation::real_circuits_xy_curvature_and_lap_length",
                crate::foundation::real_circuits_xy_curvature_and_lap_length,
            ),
            (
                "ocp_qss::real_circuits_simple_power_unit_matches_forward_backward_profile",
                crate::ocp_qss::real_circuits_simple_power_unit_matches_forward_backward_profile,
            ),
            (
                "ocp_reference::real_circuit_lap_times_match_the_cvxpy_reference",
                crate::ocp_reference::real_circuit_lap_times_match_the_cvxpy_reference,
            ),
            (
                "ocp_sensitivity::silverstone_dual_sensitivities_match_finite_differences",
                crate::ocp_sensitivity::silverstone_dual_sensitivities_match_finite_differences,
            ),
            (
                "energy_sweep::silverstone_sweep_at_10_m",
                crate::energy_sweep::silverstone_sweep_at_10_m,
            ),
            (
                "ocp_infeasible::impossible_targets_are_named_at_silverstone",
                crate::ocp_infeasible::impossible_targets_are_named_at_silverstone,
            ),
            (
                "envelope_fit::budapest_f1_at_the_limit_fits_the_true_envelope",
                crate::envelope_fit::budapest_f1_at_the_limit_fits_the_true_envelope,
            ),
        ],
    );
}

#[test]
fn shared_real_logger_files() {
    run_all(
        "shared_real_logger_files",
        &[
            (
                "real_logs::racecapture_axes_are_found_against_the_gps_path",
                crate::real_logs::racecapture_axes_are_found_against_the_gps_path,
            ),
            (
                "real_logs::racecapture_laps_match_the_loggers_times",
                crate::real_logs::racecapture_laps_match_the_loggers_times,
            ),
            (
                "logger_racechrono::real_export_keeps_channels_units_sources_and_lap_13",
                crate::logger_racechrono::real_export_keeps_channels_units_sources_and_lap_13,
            ),
            (
                "logger_racechrono::real_export_inspect_lists_lap_13_complete",
                crate::logger_racechrono::real_export_inspect_lists_lap_13_complete,
            ),
        ],
    );
}

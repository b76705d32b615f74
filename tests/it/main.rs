//! lapmcap's integration tests, one test binary (one link of the heavy dependencies
//! instead of one per file). Each module is one area of the pipeline; `common` finds
//! `../shared` and the reference Python (a test that cannot find them records a skip),
//! `ocp_util` and `logger_util` hold the solver and logger helpers.

mod common;
mod logger_util;
mod ocp_util;

mod batch;
mod compare;
mod decode;
mod decode_robust;
mod energy_plan;
mod energy_sweep;
mod envelope_fit;
mod foundation;
mod fuzz;
mod layouts;
mod logger;
mod logger_cli;
mod logger_csv;
mod logger_harrys;
mod logger_racebox;
mod logger_racechrono;
mod logger_trackaddict;
mod logger_vbox;
mod ocp_cli;
mod ocp_infeasible;
mod ocp_qss;
mod ocp_reference;
mod ocp_sensitivity;
mod ocp_sweep;
mod ocp_tightness;
mod outputs_mcap;
mod outputs_rrd;
mod real_driving;
mod real_logs;
mod report;
mod robust_hostile;
mod robust_laps;
mod robust_mutations;
mod robust_outputs;
mod shared_data;
mod sim_layouts;

//! Write a TEST FIXTURE model that takes control (seeded random weights at the real DFN
//! sizes; styles and seed states `idle` and `walk`, see `dfn::fixture::control_spec`), for the
//! C steering example: `cargo run -p dfn-ffi --example write_control_fixture -- OUT.dfn`.
//! Its motion is not natural; it exercises the control surface of the C API
//! (examples/c/steer.c, run by scripts/check-ffi.sh).

use dfn_rt::fixture;
use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(out) = std::env::args_os().nth(1) else {
        eprintln!("usage: write_control_fixture OUT.dfn");
        return ExitCode::from(2);
    };
    let bytes = fixture::control_model_bytes(
        fixture::dfn_default_dims(),
        &fixture::Hidden::dfn_default(),
        1,
    );
    match std::fs::write(&out, bytes) {
        Ok(()) => {
            println!(
                "wrote controllable FIXTURE model (random weights) to {}",
                out.to_string_lossy()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("write_control_fixture: {}: {e}", out.to_string_lossy());
            ExitCode::FAILURE
        }
    }
}

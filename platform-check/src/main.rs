//! `dfn-platform-check [MODEL [RECORD]]`: the long streams of `tests/platform_stream.rs`
//! (`tests/common/stream_hash.rs`) hashed and compared with the record, as a binary with no
//! dependency but the runtime, so that it cross-builds quickly for the platforms CI checks
//! under emulation (`scripts/check-platforms.sh`, docs/reliability.md). Exits 0 when the hash
//! is the recorded one, 1 when it is not, 2 on an error.

use std::process::ExitCode;
use std::sync::Arc;

#[path = "../../tests/common/stream_hash.rs"]
mod stream_hash;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let model = args
        .next()
        .unwrap_or_else(|| format!("{ROOT}/assets/models/dfn-control.dfn"));
    let golden = args
        .next()
        .unwrap_or_else(|| format!("{ROOT}/tests/golden/platform_stream.txt"));
    let run = || -> Result<Result<(), String>, String> {
        let m = dfn::Model::load(&model).map_err(|e| format!("{model}: {e}"))?;
        let g = std::fs::read_to_string(&golden).map_err(|e| format!("{golden}: {e}"))?;
        let line = stream_hash::record(&Arc::new(m))?;
        print!("{line}");
        Ok(stream_hash::compare(&g, &line))
    };
    match run() {
        Ok(Ok(())) => {
            println!("the same stream as recorded ({golden})");
            ExitCode::SUCCESS
        }
        Ok(Err(e)) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

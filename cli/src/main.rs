//! `dfn`: inspect models and generate motion from the command line.

mod bundled;
mod convert;
mod data_cmd;
mod eval_cmd;

mod generate;
mod steer;
mod train_cmd;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dfn",
    version,
    about = "Dynamic Future Net motion runtime: inspect models, generate motion"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate a model's rollouts against the data: stability, diversity, realism, foot
    /// skating, transitions, and for a controllable model speed, turning, direction changes,
    /// paths and styles; writes eval.json and PNG figures (docs/evaluation.md).
    Eval(eval_cmd::EvalArgs),
    /// Train a model from a RON config (three stages, checkpoints, loss logs) and export it.
    Train(train_cmd::TrainArgs),
    /// Dataset tools (`dfn data check`).
    Data(data_cmd::DataArgs),
    /// Print a model's manifest summary: dims, parameters, FLOPs per tick, seed states,
    /// control styles with their speed and turn ranges, foot contacts.
    Inspect {
        /// Model file (.dfn). Default: the model built into this binary (a copy of
        /// assets/models/dfn-control.dfn made at compile time).
        model: Option<PathBuf>,
    },
    /// Stream motion from a model (free, or directed by a controllable model's style,
    /// velocity, turn or a path) and write it as BVH on the canonical skeleton, or retarget it
    /// onto a glTF rig (--rig) and write the rig with the animation as GLB.
    Generate(Box<generate::GenerateArgs>),
    /// Rewrite a model with its weight matrices stored as bf16 (half the bytes a tick reads),
    /// int8 with per-row scales (a quarter) or f32.
    Convert(convert::ConvertArgs),
    /// Write the project's procedural mannequin (canonical skeleton, a box per bone, skinned)
    /// as GLB; the bundled copy is assets/mannequin.glb.
    Mannequin(generate::MannequinArgs),
    /// Write a TEST FIXTURE model with seeded random weights at the real DFN sizes (for
    /// benchmarks and pipeline tests; it does not produce natural motion).
    Fixture {
        /// RNG seed of the weights.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// A controllable fixture (styles idle and walk, docs/control.md).
        #[arg(long)]
        control: bool,
        /// Output file (.dfn).
        #[arg(long)]
        out: PathBuf,
    },
}

/// The `dfn inspect` report of the model at `path` (the built-in model when `None`).
fn inspect(path: Option<&std::path::Path>) -> Result<String, String> {
    use std::fmt::Write;
    let (m, file) = bundled::load(path)?;
    let mut o = String::new();
    let man = m.manifest();
    let d = m.dims();
    _ = writeln!(o, "model        {}", man.name);
    _ = writeln!(o, "file         {file}");
    _ = writeln!(o, "rate         {} Hz", m.rate_hz());
    _ = writeln!(
        o,
        "dims         joints {} feature {} z {}+{} m {} h {}x{} s {} f {} horizon {}",
        d.joints, d.feature, d.z_pose, d.z_vel, d.m, d.h_layers, d.h, d.s, d.f, d.horizon
    );
    _ = writeln!(o, "parameters   {}", m.parameter_count());
    _ = writeln!(
        o,
        "weights      {}, {} B of weight matrices",
        m.file().weight_dtype().map_or("mixed", |d| d.name()),
        convert::weight_bytes(m.file())
    );
    _ = writeln!(o, "tensors      {}", man.tensors.len());
    _ = writeln!(o, "flops/tick   {}", m.flops_per_tick());
    let net = m.networks();
    for (name, mlp) in [
        ("prior_f", &net.prior_f),
        ("m_net", &net.m_net),
        ("prior_s", &net.prior_s),
        ("z_net", &net.z_net),
        ("dec_quat", &net.dec_quat),
        ("dec_vel", &net.dec_vel),
        ("pose_enc", &net.pose_enc),
        ("post_s", &net.post_s),
        ("post_f", &net.post_f),
    ] {
        let widths: Vec<String> = std::iter::once(mlp.input())
            .chain(mlp.layers.iter().map(|l| l.output))
            .map(|w| w.to_string())
            .collect();
        _ = writeln!(o, "  {name:<10} {}", widths.join(" -> "));
    }
    _ = writeln!(
        o,
        "skeleton     {} joints: {}",
        m.skeleton().len(),
        m.skeleton().names.join(" ")
    );
    _ = writeln!(o, "seed states  {}", m.seed_state_count());
    for s in &man.seed_states {
        _ = writeln!(o, "  {:<12} class {:<8} {}", s.name, s.class, s.source);
    }
    match m.control() {
        Some(c) => {
            _ = writeln!(
                o,
                "control      {} styles (velocity scale {} m/s, turn scale {} rad/s, dropout {}, \
                 style guidance {})",
                c.styles.len(),
                c.velocity_scale,
                c.turn_scale,
                c.dropout,
                c.style_guidance
            );
            for s in &c.styles {
                let loco = s.speed[1] >= dfn::generator::control::MIN_LOCOMOTION_SPEED;
                _ = writeln!(
                    o,
                    "  {:<12} speed {:.2}..{:.2} m/s{}  turn {:+.2}..{:+.2} rad/s ({:+.0}..{:+.0} deg/s)  {:.1} min",
                    s.name,
                    s.speed[0],
                    s.speed[1],
                    if loco { "" } else { " (no locomotion)" },
                    s.turn[0],
                    s.turn[1],
                    s.turn[0].to_degrees(),
                    s.turn[1].to_degrees(),
                    s.minutes
                );
            }
        }
        None => {
            _ = writeln!(
                o,
                "control      none (no styles: the model takes no commands)"
            )
        }
    }
    match &man.contacts {
        Some(c) => {
            _ = writeln!(
                o,
                "foot lock    {} feet, contact within {} m of the ground",
                c.feet.len(),
                c.threshold
            );
            let names = &m.skeleton().names;
            for f in &c.feet {
                _ = writeln!(
                    o,
                    "  {:<12} ground {:.3} m, {} {:.3} m",
                    names[f.ankle], f.ankle_ground, names[f.toe], f.toe_ground
                );
            }
        }
        None => _ = writeln!(o, "foot lock    unavailable (no foot contacts in the file)"),
    }
    let sm = m.sampling();
    _ = writeln!(
        o,
        "sampling     future {} current {} (noise scales at temperature 1{})",
        sm.future,
        sm.current,
        if man.sampling.is_none() {
            "; none in the file: the plain prior"
        } else {
            ""
        }
    );
    if let Some(f) = man.control.as_ref().and_then(|c| c.free_sampling) {
        _ = writeln!(
            o,
            "             future {} current {} when not directed (no velocity or turn command)",
            f.future, f.current
        );
    }
    let p = &man.provenance;
    _ = writeln!(o, "command      {}", p.command);
    _ = writeln!(o, "date         {}", p.date);
    _ = writeln!(o, "data         {} item(s)", p.data.len());
    if !p.notes.is_empty() {
        _ = writeln!(o, "notes        {}", p.notes);
    }
    Ok(o)
}

/// Parse `--sampling FUTURE,CURRENT` (noise scales of the future and current latents).
fn parse_sampling(text: &str) -> Result<dfn::model::Sampling, String> {
    let err = || format!("{text:?}: expected FUTURE,CURRENT, e.g. 0.8,0 (each within 0..=10)");
    let (f, c) = text.split_once(',').ok_or_else(err)?;
    let s = dfn::model::Sampling {
        future: f.trim().parse().map_err(|_| err())?,
        current: c.trim().parse().map_err(|_| err())?,
    };
    if s.is_valid() { Ok(s) } else { Err(err()) }
}

/// Write `text` to stdout. A closed pipe (`dfn inspect m.dfn | head`) is not an error: the
/// reader has what it wanted.
fn emit(text: &str) -> Result<(), String> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(format!("stdout: {e}")),
        _ => Ok(()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Inspect { model } => inspect(model.as_deref()).and_then(|t| emit(&t)),
        Command::Eval(a) => eval_cmd::run(a),
        Command::Data(a) => data_cmd::run(a),
        Command::Train(a) => train_cmd::run(a),
        Command::Generate(args) => generate::generate(*args),
        Command::Mannequin(args) => generate::mannequin(args),
        Command::Convert(a) => convert::run(a),
        Command::Fixture { seed, control, out } => {
            let d = dfn::fixture::dfn_default_dims();
            let h = dfn::fixture::Hidden::dfn_default();
            let bytes = if control {
                dfn::fixture::control_model_bytes(d, &h, seed)
            } else {
                dfn::fixture::model_bytes(d, &h, &["idle", "walk"], seed)
            };
            std::fs::write(&out, bytes)
                .map_err(|e| format!("{}: {e}", out.display()))
                .map(|()| println!("wrote FIXTURE model (random weights) to {}", out.display()))
        }
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dfn: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn sampling_flag_parses_and_rejects() {
        let s = super::parse_sampling("0.8, 0").unwrap();
        assert_eq!((s.future, s.current), (0.8, 0.0));
        for bad in ["", "1", "1,", "a,1", "1,-0.5", "11,0", "nan,1", "1,inf"] {
            assert!(super::parse_sampling(bad).is_err(), "{bad:?}");
        }
    }
}

//! `dfn`: inspect models and generate motion from the command line.

use clap::{Parser, Subcommand};
use dfn::io::bvh::Bvh;
use dfn::io::canonical::{self, Frame};
use dfn::{Character, Model};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

/// The bundled model, relative to the workspace root.
const DEFAULT_MODEL: &str = "assets/models/cmu-mixed.dfn";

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
    /// Print a model's manifest summary: dims, parameters, FLOPs per tick, seed states.
    Inspect {
        /// Model file (.dfn).
        model: PathBuf,
    },
    /// Stream motion from a model and write it as BVH on the canonical skeleton.
    Generate {
        /// Model file (.dfn). Default: the bundled assets/models/cmu-mixed.dfn.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Seed state name (default: the model's first).
        #[arg(long)]
        seed_state: Option<String>,
        /// Prime from this BVH on the canonical skeleton instead of a seed state.
        #[arg(long, conflicts_with = "seed_state")]
        prefix: Option<PathBuf>,
        /// RNG seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Seconds of motion.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Noise temperature (1 = the model's distribution).
        #[arg(long, default_value_t = 1.0)]
        temperature: f32,
        /// Output file (.bvh).
        #[arg(long)]
        out: PathBuf,
    },
    /// Write a TEST FIXTURE model with seeded random weights at the real DFN sizes (for
    /// benchmarks and pipeline tests; it does not produce natural motion).
    Fixture {
        /// RNG seed of the weights.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output file (.dfn).
        #[arg(long)]
        out: PathBuf,
    },
}

fn load(path: &std::path::Path) -> Result<Model, String> {
    Model::load(path).map_err(|e| match e {
        dfn::model::ModelError::Io(_) => e.to_string(),
        _ => format!("{}: {e}", path.display()),
    })
}

fn inspect(path: &std::path::Path) -> Result<(), String> {
    let m = load(path)?;
    let man = m.manifest();
    let d = m.dims();
    println!("model        {}", man.name);
    println!("file         {}", path.display());
    println!("rate         {} Hz", m.rate_hz());
    println!(
        "dims         joints {} feature {} z {}+{} m {} h {}x{} s {} f {} horizon {}",
        d.joints, d.feature, d.z_pose, d.z_vel, d.m, d.h_layers, d.h, d.s, d.f, d.horizon
    );
    println!("parameters   {}", m.parameter_count());
    println!("tensors      {}", man.tensors.len());
    println!("flops/tick   {}", m.flops_per_tick());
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
        println!("  {name:<10} {}", widths.join(" -> "));
    }
    println!(
        "skeleton     {} joints: {}",
        m.skeleton().len(),
        m.skeleton().names.join(" ")
    );
    println!("seed states  {}", m.seed_state_count());
    for s in &man.seed_states {
        println!("  {:<12} class {:<8} {}", s.name, s.class, s.source);
    }
    let p = &man.provenance;
    println!("command      {}", p.command);
    println!("date         {}", p.date);
    println!("data         {} item(s)", p.data.len());
    if !p.notes.is_empty() {
        println!("notes        {}", p.notes);
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn generate(
    model: Option<PathBuf>,
    seed_state: Option<String>,
    prefix: Option<PathBuf>,
    seed: u64,
    seconds: f64,
    temperature: f32,
    out: PathBuf,
) -> Result<(), String> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 86_400.0) {
        return Err("--seconds must be within (0, 86400]".into());
    }
    let path = model.unwrap_or_else(|| {
        let local = PathBuf::from(DEFAULT_MODEL);
        if local.exists() {
            local
        } else {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join(DEFAULT_MODEL)
        }
    });
    let m = Arc::new(load(&path)?);
    let mut c = match (&seed_state, &prefix) {
        (_, Some(p)) => {
            let b = Bvh::load(p).map_err(|e| format!("{}: {e}", p.display()))?;
            let (rot, hips) = canonical::prefix_from_bvh(m.skeleton(), &b)
                .map_err(|e| format!("{}: {e}", p.display()))?;
            Character::from_prefix(m.clone(), &rot, &hips, seed).map_err(|e| e.to_string())?
        }
        (Some(name), None) => Character::with_seed_state(m.clone(), name, seed).map_err(|_| {
            let names: Vec<&str> = m.seed_state_names().collect();
            format!(
                "unknown seed state {name:?}; the model has: {}",
                names.join(", ")
            )
        })?,
        (None, None) => Character::new(m.clone(), 0, seed).map_err(|e| e.to_string())?,
    };
    c.set_temperature(temperature).map_err(|e| e.to_string())?;
    let ticks = (seconds * m.rate_hz() as f64).round().max(1.0) as usize;
    let mut frames = Vec::with_capacity(ticks);
    for i in 0..ticks {
        if i > 0 {
            c.tick();
        }
        frames.push(Frame {
            root: c.root_transform(),
            joints: c.pose().to_vec(),
        });
    }
    let bvh = canonical::to_bvh(m.skeleton(), m.rate_hz(), &frames);
    bvh.save(&out)
        .map_err(|e| format!("{}: {e}", out.display()))?;
    println!(
        "wrote {} frames ({:.2} s at {} Hz) to {}{}",
        ticks,
        ticks as f64 / m.rate_hz() as f64,
        m.rate_hz(),
        out.display(),
        if c.fault_ticks() > 0 {
            format!(" ({} fault ticks)", c.fault_ticks())
        } else {
            String::new()
        }
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Inspect { model } => inspect(&model),
        Command::Generate {
            model,
            seed_state,
            prefix,
            seed,
            seconds,
            temperature,
            out,
        } => generate(model, seed_state, prefix, seed, seconds, temperature, out),
        Command::Fixture { seed, out } => {
            let d = dfn::dfn::fixture::dfn_default_dims();
            let h = dfn::dfn::fixture::Hidden::dfn_default();
            std::fs::write(
                &out,
                dfn::dfn::fixture::model_bytes(d, &h, &["idle", "walk"], seed),
            )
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

//! Development driver: `cargo run --release -p dfn-train --example train -- CONFIG [--resume]`.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let c = dfn_train::config::TrainConfig::load(std::path::Path::new(&args[1])).unwrap();
    let resume = args.iter().any(|a| a == "--resume");
    let cmd = args.join(" ");
    match dfn_train::trainer::train(&c, &cmd, resume) {
        Ok(p) => println!("wrote {}", p.display()),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1)
        }
    }
}

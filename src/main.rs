//! `lacquer`: the command line that wires the stages together
//! (importer -> compiler -> renderer -> golden).

mod bench;
mod compile_cmd;
mod error;
mod golden;
mod inspect;
mod render_cmd;
mod samples_gen;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use error::{exit, CliError};

#[derive(Parser)]
#[command(name = "lacquer", version, about = "Layered PBR material pipeline: import, compile, render, check")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Options every command that reads an asset shares.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct InputArgs {
    /// Allow texture and buffer paths that leave the asset's folder.
    #[arg(long)]
    pub allow_outside_textures: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Print an asset's materials in the layered model.
    Inspect {
        asset: PathBuf,
        /// JSON that validates against schemas/lacquer-material.schema.json.
        #[arg(long)]
        json: bool,
        /// Read only the materials: no buffers or images (a file without them still inspects).
        #[arg(long)]
        materials_only: bool,
        #[command(flatten)]
        input: InputArgs,
    },
    /// Write the specialised WGSL of every material and its statistics.
    Compile {
        asset: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Skip the optimisation passes (to compare against them).
        #[arg(long)]
        no_optimize: bool,
        #[command(flatten)]
        input: InputArgs,
    },
    /// Render a turntable of EXR frames (the built-in sample without ASSET).
    Render {
        asset: Option<PathBuf>,
        #[command(flatten)]
        settings: render_cmd::RenderArgs,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        input: InputArgs,
    },
    /// Golden-image checks of the samples with idiff.
    Golden {
        #[command(subcommand)]
        action: golden::GoldenCommand,
    },
    /// Measure render throughput, time to first frame and peak memory.
    Bench(bench::BenchArgs),
    /// Print the JSON Schema of the native material format.
    Schema,
    /// Regenerate the sample assets (developers).
    #[command(hide = true)]
    GenerateSamples { dir: PathBuf },
}

fn run(cli: Cli) -> Result<i32, CliError> {
    match cli.command {
        Command::Inspect { asset, json, materials_only, input } => {
            inspect::run(&asset, json, materials_only, &input).map(|_| exit::OK)
        }
        Command::Compile { asset, out, no_optimize, input } => {
            compile_cmd::run(&asset, &out, !no_optimize, &input).map(|_| exit::OK)
        }
        Command::Render { asset, settings, out, input } => {
            render_cmd::run(asset.as_deref(), &settings, &out, &input).map(|_| exit::OK)
        }
        Command::Golden { action } => golden::run(action),
        Command::Bench(args) => bench::run(&args).map(|_| exit::OK),
        Command::Schema => {
            print!("{}", lacquer_schema::json_schema_text());
            Ok(exit::OK)
        }
        Command::GenerateSamples { dir } => samples_gen::write_all(&dir).map(|_| exit::OK),
    }
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { exit::USAGE } else { exit::OK };
            let _ = e.print();
            std::process::exit(code);
        }
    };
    let code = match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    };
    std::process::exit(code);
}

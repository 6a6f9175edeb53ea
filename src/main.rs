//! `lacquer`: the command line that wires the stages together
//! (importer -> compiler -> renderer -> golden).

mod bench;
mod bench_compiler;
mod compile_cmd;
mod error;
mod golden;
mod inspect;
mod render_cmd;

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
    /// USD variant selection (repeatable): every prim with variant set SET selects NAME.
    #[arg(long = "variant", value_name = "SET=NAME", value_parser = parse_variant)]
    pub variants: Vec<(String, String)>,
}

fn parse_variant(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((set, name)) if !set.is_empty() && !name.is_empty() => Ok((set.to_string(), name.to_string())),
        _ => Err(format!("{s:?} is not SET=NAME")),
    }
}

impl InputArgs {
    /// The importer's options these arguments ask for.
    pub fn import_options(&self) -> lacquer_importer::ImportOptions {
        lacquer_importer::ImportOptions {
            allow_outside_textures: self.allow_outside_textures,
            usd: lacquer_importer::UsdOptions { variants: self.variants.clone(), ..Default::default() },
            ..Default::default()
        }
    }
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
    /// Compile every material to its specialised WGSL: write the shaders and their
    /// statistics (--out), print the talk's table (--stats) or JSON (--json).
    Compile {
        asset: PathBuf,
        /// Folder for the shaders and stats.json.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print per material: variant, passes, naga expressions, SPIR-V instructions,
        /// texture samples and full-screen frame time at 1920x1080 and 512x512 on the device.
        #[arg(long)]
        stats: bool,
        /// Print the statistics (with the frame times) as a JSON list, one object per material.
        #[arg(long)]
        json: bool,
        /// Skip the optimisation passes: every material gets the uber-shader with every
        /// feature (to compare against them).
        #[arg(long)]
        no_optimize: bool,
        /// Do not run the optimisation pass NAME (repeatable), to see what it does.
        #[arg(long = "skip-pass", value_name = "NAME")]
        skip_passes: Vec<String>,
        /// Frames averaged per frame time (0: no frame times; pipeline creation is still timed).
        #[arg(long, default_value_t = 3)]
        timing_frames: u32,
        /// Samples per pixel of the timed frames: 1 (a full-screen quad has no edge to
        /// multisample) or 4 (as `render` draws).
        #[arg(long, default_value_t = lacquer_renderer::TIMING_SAMPLES, value_parser = compile_cmd::parse_timing_samples)]
        timing_samples: u32,
        /// Adapter for the frame times: a substring of its name, or a backend.
        #[arg(long)]
        adapter: Option<String>,
        /// Compile a scene without lights for the environment alone, as `render
        /// --no-default-light` renders it (no light loop).
        #[arg(long)]
        no_default_light: bool,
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
}

fn run(cli: Cli) -> Result<i32, CliError> {
    match cli.command {
        Command::Inspect { asset, json, materials_only, input } => {
            inspect::run(&asset, json, materials_only, &input).map(|_| exit::OK)
        }
        Command::Compile {
            asset,
            out,
            stats,
            json,
            no_optimize,
            skip_passes,
            timing_frames,
            timing_samples,
            adapter,
            no_default_light,
            input,
        } => {
            let args = compile_cmd::CompileArgs {
                out,
                stats,
                json,
                optimize: !no_optimize,
                skip_passes: lacquer_compiler::passes::mask(&skip_passes).map_err(CliError::Usage)?,
                timing_frames,
                timing_samples,
                adapter,
                default_light: !no_default_light,
            };
            compile_cmd::run(&asset, &args, &input).map(|_| exit::OK)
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

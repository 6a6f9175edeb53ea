//! `lacquer`: the command line that wires the stages together
//! (importer -> compiler -> renderer -> golden).

mod batch;
mod bench;
mod bench_accuracy;
mod bench_compiler;
mod compile_cmd;
mod error;
mod farm;
mod golden;
mod image_metrics;
mod inspect;
mod interrupt;
mod output;
mod preview;
mod render_cmd;
mod turntables;
mod validate_cmd;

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
#[derive(clap::Args, Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InputArgs {
    /// Allow the files the asset names (textures, buffers, USD layers, the dome light's
    /// texture) anywhere: every folder an allowed root. They must still be regular files.
    #[arg(long)]
    pub allow_outside_textures: bool,
    /// Allow the files the asset names inside DIR too, besides the asset's own folder
    /// (repeatable; symbolic links are resolved before the check).
    #[arg(long = "allow-root", value_name = "DIR")]
    #[serde(default)]
    pub allow_roots: Vec<PathBuf>,
    /// Bytes read from one file the asset names, a data URI or the asset file itself
    /// (default 2 GiB).
    #[arg(long, value_name = "BYTES")]
    #[serde(default)]
    pub max_buffer_bytes: Option<u64>,
    /// Elements in one accessor, with or without a buffer view (default 268435456).
    #[arg(long, value_name = "N")]
    #[serde(default)]
    pub max_accessor_elements: Option<u64>,
    /// Decoded texture memory of one asset, summed over its images: 4 bytes a pixel for an
    /// 8-bit image kept 8-bit, 16 for one decoded to floats (default 8 GiB).
    #[arg(long, value_name = "BYTES")]
    #[serde(default)]
    pub max_texture_memory: Option<u64>,
    /// The largest width or height an image's header may declare (textures, USD textures,
    /// --env, a dome light's texture), checked before decoding (default 16384).
    #[arg(long, value_name = "PIXELS", value_parser = clap::value_parser!(u64).range(1..))]
    #[serde(default)]
    pub max_image_side: Option<u64>,
    /// The most pixels an image's header may declare, checked before decoding (default
    /// 67108864, 64 Mi).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    #[serde(default)]
    pub max_image_pixels: Option<u64>,
    /// Punctual lights a scene keeps, the strongest (largest colour channel times
    /// intensity), with a warning naming how many were dropped: 1 to 16, the shader's light
    /// array (default 16).
    #[arg(long, value_name = "N", value_parser = parse_max_lights)]
    #[serde(default)]
    pub max_lights: Option<usize>,
    /// Variant selection (repeatable). SET=NAME (USD): every prim with variant set SET
    /// selects NAME. NAME alone (glTF): the KHR_materials_variants variant NAME (`inspect`
    /// lists them); a name the asset lacks exits 3 listing those it has.
    #[arg(long = "variant", value_name = "[SET=]NAME", value_parser = parse_variant)]
    pub variants: Vec<(String, String)>,
    /// Seconds one USD stage may take in the bridge (usd-core composing and reading it)
    /// before the bridge is killed and the import fails (default 300).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub usd_timeout: Option<f64>,
    /// Seconds the USD bridge may take to start (Python importing usd-core) before it is
    /// killed and the import fails (default 15).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub usd_handshake_timeout: Option<f64>,
}

// Seconds as a number, so a farm plan carries `300`, not a Duration's fields.
fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x > 0.0 && x <= 1e7 => Ok(x),
        _ => Err(format!("{s:?} is not a number of seconds above 0")),
    }
}

/// A light count from 1 to the shader's array (`lacquer_schema::limits::MAX_LIGHTS`).
pub(crate) fn parse_max_lights(s: &str) -> Result<usize, String> {
    let max = lacquer_schema::limits::MAX_LIGHTS;
    match s.parse::<usize>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n),
        _ => Err(format!("{s:?} is not a number of lights from 1 to {max} (the shader's light array holds {max})")),
    }
}

/// SET=NAME, or NAME alone (a glTF material variant: the set is empty).
pub(crate) fn parse_variant(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((set, name)) if !set.is_empty() && !name.is_empty() => Ok((set.to_string(), name.to_string())),
        None if !s.is_empty() => Ok((String::new(), s.to_string())),
        _ => Err(format!("{s:?} is not SET=NAME or NAME")),
    }
}

impl InputArgs {
    /// The importer's options these arguments ask for.
    pub fn import_options(&self) -> lacquer_importer::ImportOptions {
        let defaults = lacquer_importer::UsdOptions::default();
        lacquer_importer::ImportOptions {
            allow_outside_textures: self.allow_outside_textures,
            allow_roots: self.allow_roots.clone(),
            limits: self.limits(),
            // The last bare NAME is the glTF material variant.
            material_variant: self.variants.iter().rev().find(|(set, _)| set.is_empty()).map(|(_, name)| name.clone()),
            usd: lacquer_importer::UsdOptions {
                variants: self.variants.iter().filter(|(set, _)| !set.is_empty()).cloned().collect(),
                timeout: self.usd_timeout.map_or(defaults.timeout, std::time::Duration::from_secs_f64),
                handshake_timeout: self
                    .usd_handshake_timeout
                    .map_or(defaults.handshake_timeout, std::time::Duration::from_secs_f64),
            },
            ..Default::default()
        }
    }

    /// The limits these arguments set, the defaults elsewhere.
    pub fn limits(&self) -> lacquer_schema::limits::Limits {
        let d = lacquer_schema::limits::Limits::DEFAULT;
        lacquer_schema::limits::Limits {
            max_buffer_bytes: self.max_buffer_bytes.unwrap_or(d.max_buffer_bytes),
            max_accessor_elements: self.max_accessor_elements.unwrap_or(d.max_accessor_elements),
            max_texture_bytes: self.max_texture_memory.unwrap_or(d.max_texture_bytes),
            max_image_side: self.max_image_side.unwrap_or(d.max_image_side),
            max_image_pixels: self.max_image_pixels.unwrap_or(d.max_image_pixels),
            max_lights: self.max_lights.unwrap_or(d.max_lights),
            ..d
        }
    }

    /// The same options as command-line arguments (for a child `lacquer`).
    pub fn to_args(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.allow_outside_textures {
            out.push("--allow-outside-textures".to_string());
        }
        for (flag, v) in [
            ("--max-buffer-bytes", self.max_buffer_bytes),
            ("--max-accessor-elements", self.max_accessor_elements),
            ("--max-texture-memory", self.max_texture_memory),
            ("--max-image-side", self.max_image_side),
            ("--max-image-pixels", self.max_image_pixels),
            ("--max-lights", self.max_lights.map(|n| n as u64)),
        ] {
            if let Some(v) = v {
                out.extend([flag.to_string(), v.to_string()]);
            }
        }
        for root in &self.allow_roots {
            out.extend(["--allow-root".to_string(), root.display().to_string()]);
        }
        for (set, name) in &self.variants {
            let selection = if set.is_empty() { name.clone() } else { format!("{set}={name}") };
            out.extend(["--variant".to_string(), selection]);
        }
        for (flag, t) in [("--usd-timeout", self.usd_timeout), ("--usd-handshake-timeout", self.usd_handshake_timeout)] {
            if let Some(t) = t {
                out.extend([flag.to_string(), t.to_string()]);
            }
        }
        out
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
        /// Print the statistics (with the frame times) as a JSON list, one object per
        /// material: stdout holds the JSON alone (--stats's table goes to stderr).
        #[arg(long)]
        json: bool,
        /// Also write the wall-clock figures (compile_ms, the frame times measured on the
        /// device) into --out's files; without it two runs write the same bytes.
        #[arg(long)]
        timings: bool,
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
    /// Render turntables of EXR frames: of each ASSET (the built-in sample without one),
    /// or of every asset of a --manifest, in one process. Frames already complete are
    /// not rendered again (unless --force).
    Render {
        assets: Vec<PathBuf>,
        #[command(flatten)]
        settings: render_cmd::RenderArgs,
        /// Output folder; for several assets a template with {stem} (the asset's file
        /// stem) or {name} (its manifest name), e.g. 'renders/{stem}'.
        #[arg(long)]
        out: Option<String>,
        /// A turntables.toml: the assets and their settings (docs/turntables.md); the
        /// command line's settings are its defaults' defaults.
        #[arg(long, conflicts_with = "assets")]
        manifest: Option<PathBuf>,
        /// Render every selected frame, even those already complete.
        #[arg(long)]
        force: bool,
        /// Print the summary as JSON on stdout.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        input: InputArgs,
    },
    /// Review turntables: a labelled contact sheet PNG and a movie (MP4 through ffmpeg,
    /// an animated PNG without it) of a folder of frames, or of a batch's folders.
    Preview(preview::PreviewArgs),
    /// Render farms: plan a manifest's turntables as tasks for an engine, run one task,
    /// verify the results.
    Farm {
        #[command(subcommand)]
        action: farm::FarmCommand,
    },
    /// Golden-image checks of the samples with idiff.
    Golden {
        #[command(subcommand)]
        action: golden::GoldenCommand,
    },
    /// Measure render throughput, time to first frame and peak memory.
    Bench(bench::BenchArgs),
    /// Check assets against the glTF specification and Lacquer's importer; report as
    /// text, JSON, SARIF, JUnit or GitHub annotations. Exit 0 clean, 1 findings at or
    /// above --fail-on, 2 bad arguments or configuration, 3 an input or tool unreadable.
    Validate(validate_cmd::ValidateArgs),
    /// Print the JSON Schema of the native material format (or of validate's report).
    Schema {
        /// The schema of `validate --format json`'s report instead.
        #[arg(long)]
        validation_report: bool,
    },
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
            timings,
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
                timings,
                optimize: !no_optimize,
                skip_passes: lacquer_compiler::passes::mask(&skip_passes).map_err(CliError::Usage)?,
                timing_frames,
                timing_samples,
                adapter,
                default_light: !no_default_light,
            };
            compile_cmd::run(&asset, &args, &input).map(|_| exit::OK)
        }
        Command::Render { assets, settings, out, manifest, force, json, input } => {
            batch::run(batch::RenderCommand { assets, manifest, settings, out, input, force, json })
        }
        Command::Preview(args) => preview::run(&args).map(|_| exit::OK),
        Command::Farm { action } => farm::run(action),
        Command::Golden { action } => golden::run(action),
        Command::Bench(args) => bench::run(&args).map(|_| exit::OK),
        // validate has its own exit codes (the issue's): bad arguments and config are 2.
        Command::Validate(args) => validate_cmd::run(&args).or_else(|e| match e {
            CliError::Usage(m) => {
                eprintln!("error: {m}");
                Ok(validate_cmd::exit::USAGE)
            }
            e => Err(e),
        }),
        Command::Schema { validation_report } => {
            if validation_report {
                print!("{}", lacquer_validator::report::json_schema_text());
            } else {
                print!("{}", lacquer_schema::json_schema_text());
            }
            Ok(exit::OK)
        }
    }
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let validate = std::env::args().nth(1).as_deref() == Some("validate");
            let usage = if validate { validate_cmd::exit::USAGE } else { exit::USAGE };
            let code = if e.use_stderr() { usage } else { exit::OK };
            let _ = e.print();
            std::process::exit(code);
        }
    };
    interrupt::install();
    // A farm task sizes lavapipe's threads before any device is opened.
    if let Command::Farm { action } = &cli.command {
        farm::size_threads(action);
    }
    // A panic (already reported by the panic hook) still shuts the bridge down.
    let code = match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(cli))) {
        Ok(Ok(code)) => code,
        Ok(Err(e)) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
        Err(_) => exit::PANIC,
    };
    // The bridge lives in a static, which exit never drops: it is ended here, on every path.
    lacquer_importer::usd::shutdown();
    std::process::exit(code);
}

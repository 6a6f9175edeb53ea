//! `cargo xtask TASK`: developer tasks (see the library).

use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage: cargo xtask generate-samples DIR\n\n\
    generate-samples DIR   write the sample assets (the .glb files of samples/) into DIR, and each\n\
    \x20                      also as USD under DIR/usd/ (`cargo xtask generate-samples samples`\n\
    \x20                      regenerates the checked-in ones)\n\
    textured-large SIZE FILE   write a sphere with three SIZE x SIZE 8-bit textures (a benchmark of\n\
    \x20                      texture memory: `cargo xtask textured-large 4096 out/textured_4k.glb`)\n\
    point-instanced COUNT FILE   write a USD PointInstancer of COUNT copies of a 192-triangle torus\n\
    \x20                      (the instancing benchmark: `cargo xtask point-instanced 100000 out/pi_100k.usda`)";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["generate-samples", dir] => match xtask::samples::write_all(&PathBuf::from(dir)) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        ["textured-large", size, file] => {
            let Ok(size) = size.parse::<u32>() else {
                eprintln!("{USAGE}");
                return ExitCode::from(64);
            };
            match xtask::samples::textured_large(size)
                .and_then(|glb| std::fs::write(file, glb).map_err(|e| xtask::Error(format!("{file}: {e}"))))
            {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        ["point-instanced", count, file] => {
            let Ok(count) = count.parse::<u32>() else {
                eprintln!("{USAGE}");
                return ExitCode::from(64);
            };
            match std::fs::write(file, xtask::samples_usd::point_instanced(count)) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {file}: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        ["-h" | "--help" | "help"] => {
            println!("{USAGE}");
            ExitCode::SUCCESS
        }
        _ => {
            eprintln!("{USAGE}");
            ExitCode::from(64)
        }
    }
}

//! Prints what the importer makes of USD stages (a developer's probe).
fn main() {
    for a in std::env::args().skip(1) {
        let t = std::time::Instant::now();
        match lacquer_importer::load(std::path::Path::new(&a), &Default::default()) {
            Ok(s) => {
                let tris: usize = s.meshes.iter().map(|m| m.indices.len() / 3).sum();
                println!(
                    "{a}: {:.3}s meshes {} instances {} tris {tris} materials {} textures {} lights {} cameras {} env {:?}",
                    t.elapsed().as_secs_f64(),
                    s.meshes.len(),
                    s.instances.len(),
                    s.materials.len(),
                    s.textures.len(),
                    s.lights.len(),
                    s.cameras.len(),
                    s.environment
                );
                for d in &s.diagnostics {
                    println!("   {:?} [{}] {}: {}", d.severity, d.code, d.location, &d.message[..d.message.len().min(200)]);
                }
            }
            Err(e) => println!("{a}: ERROR {e}"),
        }
    }
}

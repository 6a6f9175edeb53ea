include!("../build/shared_assets.rs");

fn main() {
    detect_shared_assets("../../shared/assets");
}
